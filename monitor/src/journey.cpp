#include "safescad/monitor/journey.hpp"

namespace safescad::monitor {

Rewards Rewards::defaults() {
  Rewards r;
  r.nuisance = {0.0, 2.0, 1.0, 4.0};  // index = alert bits a1a2: 00, 01 (haptic), 10 (acoustic), 11
  r.risk = {std::vector<double>{0.0, 0.0}, std::vector<double>{1.0, 0.3}, std::vector<double>{8.0, 2.0}};
  return r;
}

void JourneyAccount::accrue(double dt_s, std::optional<Level> truth, uint32_t alerts, int speed_level,
                            double distance_km) noexcept {
  if (dt_s <= 0) return;
  seconds_.add(dt_s);
  if (alerts < r_.nuisance.size()) nuisance_.add(r_.nuisance[alerts] * dt_s);
  progress_.add(distance_km);
  if (truth && *truth != Level::Unknown) {
    const auto l = static_cast<size_t>(*truth);
    time_in_[l].add(dt_s);
    const auto& row = r_.risk[l];
    if (speed_level >= 0 && static_cast<size_t>(speed_level) < row.size())
      risk_.add(row[static_cast<size_t>(speed_level)] * dt_s);
  }
}

nlohmann::json JourneyAccount::to_json() const {
  return nlohmann::json{
      {"sim_seconds", sim_seconds()},
      {"nuisance", nuisance()},
      {"progress_km", progress_km()},
      {"risk", risk()},
      {"level_changes", level_changes_},
      {"time_in_level_s", {{"A", time_in_[0].value()}, {"S", time_in_[1].value()}, {"I", time_in_[2].value()}}}};
}

}  // namespace safescad::monitor
