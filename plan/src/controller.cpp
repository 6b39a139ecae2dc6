#include "safescad/plan/controller.hpp"

#include "safescad/clock.hpp"

namespace safescad::plan {

int level_index(Level l, const Dimensions& d) noexcept {
  const int i = static_cast<int>(l);
  if (l == Level::Unknown || i >= d.levels) return d.levels - 1;  // fail safe: least attentive
  return i;
}

Controller::Controller(const ControllerConfig& cfg, ControllerTable initial) : cfg_(cfg), table_(std::move(initial)) {
  if (!(cfg_.timer_period_s > 0)) throw StartupError("controller timer period must be > 0 s");
  if (auto r = validate_for(table_, cfg_.dims); !r)
    throw StartupError("initial controller table '" + table_.id + "': " + r.error().message);
}

Decision Controller::decide(WakeReason why, int64_t now_ns, uint64_t cause_seq) {
  const int l = *level_;
  combination_ = (l == 0) ? 0 : table_.next(l, combination_);
  if (l == 0)
    next_timer_.reset();
  else
    next_timer_ = now_ns + seconds_to_ns(cfg_.timer_period_s);
  return Decision{l, combination_, why, cause_seq};
}

std::optional<Decision> Controller::on_level(Level level, int64_t now_ns, uint64_t cause_seq) {
  const int l = level_index(level, cfg_.dims);
  if (level_ && *level_ == l) return std::nullopt;
  level_ = l;
  return decide(WakeReason::LevelChange, now_ns, cause_seq);
}

std::optional<Decision> Controller::on_timer(int64_t now_ns) {
  if (!next_timer_ || now_ns < *next_timer_) return std::nullopt;
  return decide(WakeReason::Timer, now_ns, 0);
}

Result<void> Controller::offer_table(ControllerTable t) {
  if (auto r = validate_for(t, cfg_.dims); !r) return r;
  if (t.version <= table_.version) {
    if (t.version == table_.version && t.sha256 == table_.sha256)
      return make_error("table '" + t.id + "' version " + std::to_string(t.version) + " is already active");
    return make_error("version " + std::to_string(t.version) + " is not newer than the active table's " +
                      std::to_string(table_.version) + " ('" + table_.id + "')");
  }
  table_ = std::move(t);
  ++swaps_;
  return {};
}

}  // namespace safescad::plan
