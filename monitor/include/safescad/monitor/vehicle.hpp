// Longitudinal vehicle model of the simulator: under ALKS the car follows the commanded
// speed set-point with a first-order lag; the distance travelled over a step is the exact
// integral of that speed, so journey progress has no discretisation error.
#pragma once

namespace safescad::monitor {

struct VehicleParams {
  double time_constant_s = 3.0;     // first-order lag of speed towards the set-point (journey s)
  double initial_speed_kmh = 60.0;  // speed at journey start
};

class VehicleModel {
 public:
  explicit VehicleModel(const VehicleParams& p);
  void set_setpoint(double kmh) noexcept { setpoint_ = kmh; }
  double setpoint_kmh() const noexcept { return setpoint_; }
  double speed_kmh() const noexcept { return v_; }
  /// Acceleration now, in m/s^2 (from the lag law: dv/dt = (setpoint - v) / T).
  double accel_mps2() const noexcept;
  /// Advances by dt journey seconds; returns the exact distance travelled, in km.
  double advance(double dt_s) noexcept;

 private:
  double T_;
  double v_;
  double setpoint_;
};

}  // namespace safescad::monitor
