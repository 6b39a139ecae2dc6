#include "safescad/monitor/vehicle.hpp"

#include <cmath>

namespace safescad::monitor {

VehicleModel::VehicleModel(const VehicleParams& p)
    : T_(p.time_constant_s), v_(p.initial_speed_kmh), setpoint_(p.initial_speed_kmh) {}

double VehicleModel::accel_mps2() const noexcept { return (setpoint_ - v_) / T_ / 3.6; }

double VehicleModel::advance(double dt_s) noexcept {
  if (dt_s <= 0) return 0.0;
  // v(t) = s + (v0 - s) e^{-t/T}; its integral over [0, dt] is s dt + (v0 - s) T (1 - e^{-dt/T}).
  const double decay = std::exp(-dt_s / T_);
  const double km_h_s = setpoint_ * dt_s + (v_ - setpoint_) * T_ * (1.0 - decay);  // km/h * s
  v_ = setpoint_ + (v_ - setpoint_) * decay;
  return km_h_s / 3600.0;
}

}  // namespace safescad::monitor
