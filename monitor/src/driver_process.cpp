#include "safescad/monitor/driver_process.hpp"

#include <charconv>
#include <cmath>
#include <sstream>

namespace safescad::monitor {

DriverRates::DriverRates(int alerts, int speeds)
    : m_(alerts), q_(speeds), r_(static_cast<size_t>(speeds) * (1u << alerts) * kLevels * kLevels, 0.0) {}

DriverRates DriverRates::defaults() {
  DriverRates d(2, 2);
  // Rows of reference/default-instance.md: A->S, A->I, S->A, S->I, I->A, I->S.
  const double table[4][6] = {{1 / 900.0, 1 / 7200.0, 1 / 180.0, 1 / 600.0, 1 / 600.0, 1 / 300.0},   // 00 none
                              {1 / 1800.0, 1 / 14400.0, 1 / 20.0, 1 / 1800.0, 1 / 60.0, 1 / 30.0},   // 10 acoustic
                              {1 / 1800.0, 1 / 14400.0, 1 / 15.0, 1 / 2400.0, 1 / 40.0, 1 / 25.0},   // 01 haptic
                              {1 / 3600.0, 1 / 28800.0, 1 / 10.0, 1 / 3600.0, 1 / 20.0, 1 / 20.0}};  // 11 both
  const uint32_t bits[4] = {0b00, 0b10, 0b01, 0b11};
  const int pairs[6][2] = {{0, 1}, {0, 2}, {1, 0}, {1, 2}, {2, 0}, {2, 1}};
  for (int v = 0; v < 2; ++v)
    for (int row = 0; row < 4; ++row)
      for (int k = 0; k < 6; ++k) d.set(bits[row], v, pairs[k][0], pairs[k][1], table[row][k]);
  return d;
}

double DriverRates::exit_rate(uint32_t a, int v, int from) const noexcept {
  double s = 0;
  for (int to = 0; to < kLevels; ++to)
    if (to != from) s += rate(a, v, from, to);
  return s;
}

Result<void> DriverRates::validate() const {
  static const char* names[] = {"A", "S", "I"};
  for (int v = 0; v < q_; ++v)
    for (uint32_t a = 0; a < (1u << m_); ++a)
      for (int from = 0; from < kLevels; ++from) {
        for (int to = 0; to < kLevels; ++to) {
          if (to == from) continue;
          const double r = rate(a, v, from, to);
          if (!std::isfinite(r) || r < 0)
            return make_error("driver rate " + std::string(names[from]) + "->" + names[to] + " for alerts " +
                              std::to_string(a) + ", speed level " + std::to_string(v) + " must be finite and >= 0");
        }
        if (exit_rate(a, v, from) <= 0)
          return make_error("level " + std::string(names[from]) + " has no exit for alerts " + std::to_string(a) +
                            ", speed level " + std::to_string(v) + " (all its rates are 0)");
      }
  return {};
}

CtmcDriver::CtmcDriver(DriverRates rates, uint64_t seed, Level initial)
    : rates_(std::move(rates)), rng_(seed), level_(static_cast<int>(initial)) {
  draw_holding(0.0);
}

void CtmcDriver::draw_holding(double from_s) {
  const double q = rates_.exit_rate(alerts_, speed_, level_);
  next_ = q > 0 ? from_s + std::exponential_distribution<double>(q)(rng_) : std::numeric_limits<double>::infinity();
}

bool CtmcDriver::change() {
  const double t = next_;
  const double q = rates_.exit_rate(alerts_, speed_, level_);
  // Jump target with probability rate / exit rate.
  double u = std::uniform_real_distribution<double>(0.0, q)(rng_);
  int target = level_;
  for (int to = 0; to < kLevels; ++to) {
    if (to == level_) continue;
    target = to;  // the last candidate absorbs rounding
    u -= rates_.rate(alerts_, speed_, level_, to);
    if (u < 0) break;
  }
  level_ = target;
  draw_holding(t);
  return true;
}

void CtmcDriver::set_conditions(double t_s, uint32_t alert_bits, int speed_level) {
  if (alert_bits == alerts_ && speed_level == speed_) return;
  alerts_ = alert_bits;
  speed_ = speed_level;
  // Memorylessness: the residual holding time under the new rates is a fresh exponential.
  draw_holding(t_s);
}

Result<std::vector<ScriptEntry>> parse_driver_script(std::string_view text) {
  std::vector<ScriptEntry> out;
  if (text.empty()) return make_error("--driver-script is empty (expected e.g. \"0:A,10:S,30:I\")");
  size_t pos = 0;
  int n = 0;
  while (pos <= text.size()) {
    const size_t comma = text.find(',', pos);
    const std::string_view item =
        text.substr(pos, comma == std::string_view::npos ? std::string_view::npos : comma - pos);
    ++n;
    const std::string where = "--driver-script entry " + std::to_string(n) + " '" + std::string(item) + "'";
    const size_t colon = item.find(':');
    if (colon == std::string_view::npos) return make_error(where + ": expected SECONDS:LEVEL");
    const std::string_view ts = item.substr(0, colon), ls = item.substr(colon + 1);
    double t = 0;
    const auto [ptr, ec] = std::from_chars(ts.data(), ts.data() + ts.size(), t);
    if (ts.empty() || ec != std::errc() || ptr != ts.data() + ts.size())
      return make_error(where + ": time '" + std::string(ts) + "' is not a number");
    if (!std::isfinite(t) || t < 0) return make_error(where + ": time must be finite and >= 0");
    if (ls != "A" && ls != "S" && ls != "I")
      return make_error(where + ": level '" + std::string(ls) + "' is not A, S or I");
    if (!out.empty() && t <= out.back().t_s)
      return make_error(where + ": times must be strictly increasing (previous entry is at " +
                        std::to_string(out.back().t_s) + " s)");
    out.push_back({t, parse_level(ls).value()});
    if (comma == std::string_view::npos) break;
    pos = comma + 1;
  }
  return out;
}

std::string to_string(const std::vector<ScriptEntry>& s) {
  std::ostringstream o;
  for (size_t i = 0; i < s.size(); ++i) o << (i ? "," : "") << s[i].t_s << ":" << level_name(s[i].level);
  return o.str();
}

ScriptedDriver::ScriptedDriver(std::vector<ScriptEntry> script) : s_(std::move(script)) {
  while (next_ < s_.size() && s_[next_].t_s <= 0.0) level_ = s_[next_++].level;
}

double ScriptedDriver::next_change_s() const noexcept {
  return next_ < s_.size() ? s_[next_].t_s : std::numeric_limits<double>::infinity();
}

bool ScriptedDriver::change() {
  if (next_ >= s_.size()) return false;
  const Level before = level_;
  level_ = s_[next_++].level;
  return level_ != before;
}

}  // namespace safescad::monitor
