#include <spdlog/spdlog.h>

#include "safescad/monitor/source.hpp"

namespace safescad::monitor {

ReplaySource::ReplaySource(const std::string& path, Rewards rewards) : reader_(path), account_(std::move(rewards)) {}

std::optional<int64_t> ReplaySource::next_sample_ns() {
  while (!pending_ && !eof_) {
    auto row = reader_.next();
    if (!row) {
      eof_ = true;
      break;
    }
    if (!*row) {
      ++rejected_;
      spdlog::error("replay row rejected: {}", row->error().message);
      continue;
    }
    pending_ = std::move(row->value());
  }
  if (!pending_) return std::nullopt;
  return pending_->t_ns;
}

Sample ReplaySource::take_sample() {
  next_sample_ns();
  Sample s = *pending_;
  pending_.reset();
  advance_to(s.t_ns);
  if (s.valid(Field::SpeedKmh)) speed_kmh_ = s[Field::SpeedKmh];
  if (s.truth) {
    if (last_known_ && *last_known_ != *s.truth) account_.count_level_change();
    last_known_ = s.truth;
  }
  truth_ = s.truth;  // an empty true_level cell: unknown until the next row
  ++rows_;
  return s;
}

void ReplaySource::advance_to(int64_t t_ns) {
  if (t_ns <= t_ns_) return;
  const double dt = static_cast<double>(t_ns - t_ns_) / 1e9;
  // Replayed speed is held between rows (the file says nothing in between).
  account_.accrue(dt, truth_, cmd_.alerts, cmd_.speed_level, speed_kmh_ * dt / 3600.0);
  t_ns_ = t_ns;
}

void ReplaySource::start_at(int64_t t_ns) {
  while (auto t = next_sample_ns()) {
    if (*t >= t_ns) break;
    // Keep the held speed and truth of the skipped rows, as if they had been replayed.
    take_sample();
    --rows_;
    ++skipped_;
  }
  advance_to(t_ns);
}

void ReplaySource::on_command(int64_t t_ns, const Command& c) {
  advance_to(t_ns);
  cmd_ = c;
}

nlohmann::json ReplaySource::stats() const {
  return nlohmann::json{{"file", reader_.path()},
                        {"rows", rows_},
                        {"rejected_rows", rejected_},
                        {"skipped_rows", skipped_},
                        {"has_truth", reader_.has_truth()}};
}

}  // namespace safescad::monitor
