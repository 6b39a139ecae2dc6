// Design-time data for the take-over predictor: the labelled-window CSV format (the one
// format for generated and recorded data), the synthetic generator built on the monitor's
// signal model plus a documented take-over response model, and the label thresholds.
// The data are synthetic (docs/dnn.md says where each effect's direction comes from).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "safescad/analyse/dnn_model.hpp"
#include "safescad/analyse/features.hpp"

namespace safescad::learn {

/// One window: its features (NaN = missing) and the raw take-over labels.
struct Row {
  int driver = 0;
  double t_s = 0;
  int true_level = -1;                             // 0 A, 1 S, 2 I; -1 unknown (recorded data may lack it)
  std::array<double, analyse::kFeatureCount> x{};  // NaN where the feature had no support
  int intention = 1;                               // 1: the driver would take over, 0: not
  double takeover_time_s = 0;
  double takeover_quality = 0;  // 0 (poor) .. 1 (good)
};

/// Header: driver,t_s,true_level,<feature names in features.hpp order>,intention,takeover_time_s,takeover_quality.
/// An empty feature cell is a missing feature; true_level may be empty.
std::string csv_header();
void write_csv(const std::vector<Row>& rows, const std::string& path);
/// Throws StartupError naming file, line, column and value.
std::vector<Row> read_csv(const std::string& path);

/// How a driver at each level takes over (docs/dnn.md): the latent inputs are the level,
/// the driver's fixed traits drawn by the monitor's signal model (standardised: pupil z_p,
/// heart rate z_h, skin conductance z_s), the current speed v, and per-event noise.
/// The level sets the take-over readiness (base time, quality drop); the driver's own
/// arousal a = 0.5 z_h + 0.5 z_s bends time and quality in an inverted U around it.
struct TakeoverParams {
  std::array<double, 3> base_time_s{1.8, 3.0, 5.5};  // take-over time at 45 km/h, average driver, per level
  double time_pupil_gain_s = 0.25;   // per -z_p, times (1 + level): small pupils (sleepier) slow more when drowsy
  double time_arousal_curv_s = 0.7;  // inverted U: + curv * (a - optimum)^2
  double time_speed_gain_s = -0.3;   // per 15 km/h above 45 (less time budget: hastier response)
  double time_noise_s = 0.15;
  double quality_peak = 0.85;  // quality of an attentive driver at optimal arousal, 30 km/h
  std::array<double, 3> quality_level_drop{0.0, 0.3, 0.6};  // out of the loop: worse take-overs, per level
  double quality_arousal_curv = 0.3;                        // inverted U: - curv * (a - optimum)^2
  double arousal_optimum = 0.0;
  double quality_speed_gain = -0.05;  // per 30 km/h above 30 (less time budget: worse quality)
  double quality_noise = 0.03;
  // Intention: no take-over when the level-lowered arousal a - drop * level + N(0, noise)
  // is below the level's threshold (A: never).
  double arousal_level_drop = 0.9;
  double intention_noise = 0.2;
  double no_intention_below_i = -1.8;
  double no_intention_below_s = -2.0;
  // S: no take-over either when the task engagement a + noise is above this.
  double no_intention_engaged_above_s = 1.2;
};

struct GeneratorSettings {
  int drivers = 120;
  double seconds_per_driver = 400.0;
  double rate_hz = 10.0;                              // the monitor's default sensor rate
  double stride_s = 1.0;                              // one row per this much journey time
  double segment_min_s = 15.0, segment_max_s = 45.0;  // level segments
  std::array<double, 3> level_share{0.4, 0.3, 0.3};
  double dropout_scale = 1.0;  // multiplies the signal model's dropout probabilities
  /// Share of segments whose set-point is 0 km/h (the car stops, as in a minimum-risk
  /// manoeuvre: hard braking, then standstill with throttle and brake at 0), so the network
  /// sees the loop's MRM inputs; 0 (the default): set-points 30..60 km/h only.
  double stop_share = 0.0;
  uint64_t seed = 1;
  analyse::WindowSettings window;  // the stage's window (3 s)
  TakeoverParams takeover;
};

std::vector<Row> generate(const GeneratorSettings& s);

/// Label classes from the raw labels with thresholds fixed on the training drivers.
struct Labels {
  std::vector<std::array<int, 3>> cls;  // intention, time, quality class per row
};
analyse::dnn::LabelInfo fit_label_info(const std::vector<Row>& train);
std::array<int, 3> classes(const Row& r, const analyse::dnn::LabelInfo& li) noexcept;

/// Driver-wise split: every driver goes wholly to train, validation or test (seeded).
struct Split {
  std::vector<Row> train, validation, test;
};
Split split_by_driver(const std::vector<Row>& rows, double validation_share, double test_share, uint64_t seed);

}  // namespace safescad::learn
