#include "safescad/plan/controller.hpp"

#include "safescad/clock.hpp"

namespace safescad::plan {

int level_index(Level l, const Dimensions& d) noexcept {
  const int i = static_cast<int>(l);
  if (l == Level::Unknown || i >= d.levels) return d.levels - 1;  // fail safe: least attentive
  return i;
}

Controller::Controller(const ControllerConfig& cfg, ControllerTable initial, int64_t start_ns)
    : cfg_(cfg),
      table_(std::move(initial)),
      stale_ns_(seconds_to_ns(cfg.stale_after_s)),
      grace_end_(std::max<int64_t>(start_ns, 0) + seconds_to_ns(std::max(cfg.startup_grace_s, 0.0))),
      last_fresh_(grace_end_) {
  if (!(cfg_.timer_period_s > 0)) throw StartupError("controller timer period must be > 0 s");
  if (!(cfg_.stale_after_s > 0)) throw StartupError("controller stale_after_s must be > 0 s");
  if (!(cfg_.startup_grace_s >= 0)) throw StartupError("controller startup_grace_s must be >= 0 s");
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
  if (level == Level::Unknown && !level_ && now_ns < grace_end_) {
    // Alive but unable to judge yet: held; staleness still counts from the grace's end.
    held_unknown_ = cause_seq;
    return std::nullopt;
  }
  last_fresh_ = now_ns;
  escalated_ = 0;
  if (level_ && *level_ == l) return std::nullopt;
  level_ = l;
  return decide(WakeReason::LevelChange, now_ns, cause_seq);
}

std::optional<Decision> Controller::on_timer(int64_t now_ns) {
  if (in_startup_grace()) {
    if (now_ns < grace_end_) return std::nullopt;
    // The grace is over and the analyser still cannot judge: the fail-safe reading.
    level_ = cfg_.dims.levels - 1;
    return decide(WakeReason::LevelChange, now_ns, *held_unknown_);
  }
  if (!next_timer_ || now_ns < *next_timer_) return std::nullopt;
  return decide(WakeReason::Timer, now_ns, 0);
}

std::optional<Decision> Controller::on_stale(int64_t now_ns) {
  if (now_ns < next_stale_check_ns()) return std::nullopt;
  ++escalated_;
  const int worst = cfg_.dims.levels - 1;
  const int l = level_ ? std::min(worst, *level_ + 1) : worst;
  if (level_ && *level_ == l) return std::nullopt;  // already least attentive: the timer keeps running
  level_ = l;
  ++escalations_;
  return decide(WakeReason::Stale, now_ns, 0);
}

void Controller::resume_combination(int combination) noexcept {
  if (combination >= 0 && combination < cfg_.dims.combinations()) combination_ = combination;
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
