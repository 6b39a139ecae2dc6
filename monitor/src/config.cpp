#include "safescad/monitor/config.hpp"

#include <cmath>

#include "safescad/result.hpp"

namespace safescad::monitor {

namespace {
constexpr const char* kLevelKeys[] = {"A", "S", "I"};
// Order of a rates row, as in reference/default-instance.md.
constexpr int kPairs[6][2] = {{0, 1}, {0, 2}, {1, 0}, {1, 2}, {2, 0}, {2, 1}};

void read_rates(ConfigReader& sec, MonitorConfig& c) {
  DriverRates rates(c.alerts, c.speeds);
  const bool is_default = c.alerts == 2 && c.speeds == 2;
  const DriverRates defaults = DriverRates::defaults();
  for (uint32_t a = 0; a < (1u << c.alerts); ++a) {
    const std::string key = alert_key(a, c.alerts);
    std::vector<double> all;
    sec.get(key, all);
    for (int v = 0; v < c.speeds; ++v) {
      // "10/v1" overrides the row "10" for speed level 1 (rates that depend on the speed).
      const std::string vkey = key + "/v" + std::to_string(v);
      std::vector<double> row;
      sec.get(vkey, row);
      const std::string& used = row.empty() ? key : vkey;
      if (row.empty()) row = all;
      if (row.empty()) {
        if (!is_default)
          throw StartupError("configuration " + sec.where() + ": key '" + key + "' (or '" + vkey +
                             "') missing; it is required when the dimensions differ from the default instance");
        for (const auto& [from, to] : kPairs) rates.set(a, v, from, to, defaults.rate(a, v, from, to));
        continue;
      }
      if (row.size() != 6)
        throw StartupError("configuration " + sec.where() + ": key '" + used + "': " + std::to_string(row.size()) +
                           " rates, expected 6 (A->S, A->I, S->A, S->I, I->A, I->S)");
      for (size_t k = 0; k < 6; ++k) {
        if (!std::isfinite(row[k]) || row[k] < 0)
          throw StartupError("configuration " + sec.where() + ": key '" + used + "': rate " + std::to_string(row[k]) +
                             " must be finite and >= 0");
        rates.set(a, v, kPairs[k][0], kPairs[k][1], row[k]);
      }
    }
  }
  sec.finish();
  if (auto r = rates.validate(); !r) throw StartupError("configuration " + sec.where() + ": " + r.error().message);
  c.sim.rates = std::move(rates);
}

void read_rewards(ConfigReader& sec, MonitorConfig& c) {
  Rewards r = Rewards::defaults();
  const bool is_default = c.alerts == 2 && c.speeds == 2;
  if (!is_default) {
    r.nuisance.assign(1u << c.alerts, -1.0);
    for (auto& row : r.risk) row.clear();
  }
  ConfigReader n = sec.section("nuisance");
  for (uint32_t a = 0; a < (1u << c.alerts); ++a) {
    const std::string key = alert_key(a, c.alerts);
    n.get(key, r.nuisance[a], 0.0);
    if (r.nuisance[a] < 0) throw StartupError("configuration " + n.where() + ": key '" + key + "' missing");
  }
  n.finish();
  ConfigReader rk = sec.section("risk");
  for (int l = 0; l < kLevels; ++l) {
    rk.get(kLevelKeys[l], r.risk[static_cast<size_t>(l)]);
    auto& row = r.risk[static_cast<size_t>(l)];
    if (row.size() != static_cast<size_t>(c.speeds))
      throw StartupError("configuration " + rk.where() + ": key '" + kLevelKeys[l] +
                         "': " + std::to_string(row.size()) + " values, expected one per speed level (" +
                         std::to_string(c.speeds) + ")");
    for (double x : row)
      if (!std::isfinite(x) || x < 0)
        throw StartupError("configuration " + rk.where() + ": key '" + kLevelKeys[l] + "': " + std::to_string(x) +
                           " must be finite and >= 0");
  }
  rk.finish();
  sec.finish();
  c.sim.rewards = std::move(r);
}

void read_signals(ConfigReader& s, SignalParams& p) {
  s.get("driver_gaze_y_sd_deg", p.driver_gaze_y_sd_deg, 0.0, 10.0);
  s.get("driver_fixation_sd_ms", p.driver_fixation_sd_ms, 0.0, 300.0);
  s.get("driver_pupil_sd_mm", p.driver_pupil_sd_mm, 0.0, 1.0);
  s.get("driver_hr_sd_bpm", p.driver_hr_sd_bpm, 0.0, 20.0);
  s.get("driver_sc_sd_us", p.driver_sc_sd_us, 0.0, 3.0);
  s.get("fixation_cv", p.fixation_cv, 0.0, 2.0);
  s.get("pupil_noise_mm", p.pupil_noise_mm, 0.0, 2.0);
  s.get("hr_noise_bpm", p.hr_noise_bpm, 0.0, 20.0);
  s.get("sc_noise_us", p.sc_noise_us, 0.0, 5.0);
  s.get("speed_noise_kmh", p.speed_noise_kmh, 0.0, 10.0);
  s.get("steering_sd_deg", p.steering_sd_deg, 0.0, 20.0);
  s.get("lane_offset_sd_m", p.lane_offset_sd_m, 0.0, 1.0);
  s.get("eye_dropout", p.eye_dropout, 0.0, 1.0);
  s.get("cardiac_dropout", p.cardiac_dropout, 0.0, 1.0);
  s.get("eda_dropout", p.eda_dropout, 0.0, 1.0);
  s.get("vehicle_dropout", p.vehicle_dropout, 0.0, 1.0);
  s.finish();
}
}  // namespace

std::string alert_key(uint32_t bits, int alerts) {
  std::string k;
  for (int i = alerts - 1; i >= 0; --i) k += ((bits >> i) & 1u) ? '1' : '0';
  return k.empty() ? "none" : k;
}

MonitorConfig load_monitor_config(ConfigReader& r) {
  MonitorConfig c;
  r.get("source", c.source);
  r.get("replay", c.replay_path);
  r.get("record", c.record_path);
  r.get("rate_hz", c.sim.rate_hz, 0.001, 100000.0);
  r.get("journey_s", c.journey_s, 0.0, 1e8);
  int seed = 1;
  r.get("seed", seed, 0);
  c.sim.seed = static_cast<uint64_t>(seed);
  std::string script;
  r.get("driver_script", script);
  if (!script.empty()) c.sim.script = parse_driver_script(script).value_or_throw();

  ConfigReader dims = r.section("dimensions");
  int levels = kLevels;
  dims.get("levels", levels, kLevels, kLevels);  // the signal model knows A, S and I
  dims.get("alerts", c.alerts, 0, 6);
  dims.get("speeds", c.speeds, 1, 8);
  dims.finish();

  ConfigReader driver = r.section("driver");
  ConfigReader rates = driver.section("rates");
  read_rates(rates, c);
  driver.finish();

  ConfigReader rewards = r.section("rewards");
  read_rewards(rewards, c);

  ConfigReader vehicle = r.section("vehicle");
  vehicle.get("time_constant_s", c.sim.vehicle.time_constant_s, 0.01, 600.0);
  vehicle.get("initial_speed_kmh", c.sim.vehicle.initial_speed_kmh, 0.0, 300.0);
  vehicle.get("initial_setpoint_kmh", c.sim.initial.setpoint_kmh, 0.0, 300.0);
  vehicle.finish();

  ConfigReader signals = r.section("signals");
  read_signals(signals, c.sim.signals);

  ConfigReader cam = r.section("camera");
  CameraParams& k = c.camera;
  cam.get("video", k.video);
  cam.get("device", k.device, -1, 255);
  cam.get("width", k.width, 16, 8192);
  cam.get("height", k.height, 16, 8192);
  cam.get("features_out", k.features_out);
  cam.get("face_lost_s", k.face_lost_s, 0.0, 3600.0);
  cam.get("cascade", k.face.cascade);
  cam.get("landmarks", k.face.landmarks);
  cam.get("dark_level", k.face.dark_level, 0.0, 255.0);
  cam.get("min_face_contrast", k.face.min_face_contrast, 0.0, 128.0);
  cam.get("min_face_frac", k.face.min_face_frac, 0.01, 1.0);
  cam.get("frozen_frames", k.face.frozen_frames, 2, 1000);
  cam.get("calibration_s", k.eyes.calibration_s, 0.1, 600.0);
  cam.get("closed_ratio", k.eyes.closed_ratio, 0.05, 0.95);
  cam.get("open_ratio", k.eyes.open_ratio, 0.05, 0.99);
  cam.get("min_contrast", k.eyes.min_contrast, 0.0, 0.95);
  cam.get("min_calibration_blinks", k.eyes.min_calibration_blinks, 0, 100);
  cam.get("microsleep_s", k.eyes.microsleep_s, 0.05, 60.0);
  cam.get("perclos_window_s", k.eyes.perclos_window_s, 1.0, 3600.0);
  cam.get("gaze_window_s", k.eyes.gaze_window_s, 0.1, 600.0);
  cam.get("max_gaze_deg", k.eyes.max_gaze_deg, 1.0, 90.0);
  cam.finish();
  r.finish();
  return c;
}

void validate_monitor_config(const MonitorConfig& c) {
  if (c.source != "sim" && c.source != "replay" && c.source != "camera")
    throw StartupError("source must be 'sim', 'replay' or 'camera', got '" + c.source + "'");
  const bool has_video = !c.camera.video.empty(), has_device = c.camera.device >= 0;
  if (c.source == "camera" && has_video == has_device)
    throw StartupError(has_video ? "source 'camera' takes --device N or --video FILE, not both"
                                 : "source 'camera' needs --device N (V4L2) or --video FILE");
  if (c.source != "camera" && (has_video || has_device || !c.camera.features_out.empty()))
    throw StartupError(std::string(has_video    ? "--video"
                                   : has_device ? "--device"
                                                : "--features-out") +
                       " given but the source is '" + c.source + "' (add --source camera)");
  if (c.source == "replay" && c.replay_path.empty()) throw StartupError("source 'replay' needs a file (--replay FILE)");
  if (c.source == "sim" && !c.replay_path.empty())
    throw StartupError("--replay " + c.replay_path + " given but the source is 'sim' (add --source replay)");
  if (!(c.sim.rate_hz > 0 && c.sim.rate_hz <= 100000)) throw StartupError("--rate must be in (0, 100000] Hz");
  if (!(c.camera.eyes.open_ratio >= c.camera.eyes.closed_ratio))
    throw StartupError("[camera] open_ratio " + std::to_string(c.camera.eyes.open_ratio) + " must be >= closed_ratio " +
                       std::to_string(c.camera.eyes.closed_ratio));
  if (!(c.journey_s >= 0 && std::isfinite(c.journey_s))) throw StartupError("--journey must be >= 0 seconds");
}

nlohmann::json describe(const MonitorConfig& c) {
  nlohmann::json j;
  j["source"] = c.source;
  if (!c.replay_path.empty()) j["replay"] = c.replay_path;
  if (!c.record_path.empty()) j["record"] = c.record_path;
  if (c.source == "camera") {
    const CameraParams& k = c.camera;
    j["camera"] = {{"input", k.video.empty() ? "/dev/video" + std::to_string(k.device) : k.video},
                   {"width", k.width},
                   {"height", k.height},
                   {"features_out", k.features_out},
                   {"face_lost_s", k.face_lost_s},
                   {"stop_at_video_end", k.stop_at_video_end},
                   {"cascade", k.face.cascade},
                   {"landmarks", k.face.landmarks},
                   {"dark_level", k.face.dark_level},
                   {"min_face_contrast", k.face.min_face_contrast},
                   {"min_face_frac", k.face.min_face_frac},
                   {"frozen_frames", k.face.frozen_frames},
                   {"calibration_s", k.eyes.calibration_s},
                   {"closed_ratio", k.eyes.closed_ratio},
                   {"open_ratio", k.eyes.open_ratio},
                   {"min_contrast", k.eyes.min_contrast},
                   {"min_calibration_blinks", k.eyes.min_calibration_blinks},
                   {"microsleep_s", k.eyes.microsleep_s},
                   {"perclos_window_s", k.eyes.perclos_window_s},
                   {"gaze_window_s", k.eyes.gaze_window_s},
                   {"max_gaze_deg", k.eyes.max_gaze_deg}};
  }
  j["journey_s"] = c.journey_s;
  j["rate_hz"] = c.sim.rate_hz;
  j["seed"] = c.sim.seed;
  j["dimensions"] = {{"levels", kLevels}, {"alerts", c.alerts}, {"speeds", c.speeds}};
  if (!c.sim.script.empty()) j["driver_script"] = to_string(c.sim.script);
  nlohmann::json rates = nlohmann::json::object();
  for (int v = 0; v < c.speeds; ++v)
    for (uint32_t a = 0; a < (1u << c.alerts); ++a) {
      std::vector<double> row;
      for (const auto& [from, to] : kPairs) row.push_back(c.sim.rates.rate(a, v, from, to));
      rates[alert_key(a, c.alerts) + "/v" + std::to_string(v)] = row;
    }
  j["driver_rates"] = rates;
  nlohmann::json nuisance = nlohmann::json::object();
  for (uint32_t a = 0; a < (1u << c.alerts); ++a) nuisance[alert_key(a, c.alerts)] = c.sim.rewards.nuisance[a];
  j["rewards"] = {{"nuisance", nuisance},
                  {"risk", {{"A", c.sim.rewards.risk[0]}, {"S", c.sim.rewards.risk[1]}, {"I", c.sim.rewards.risk[2]}}}};
  j["vehicle"] = {{"time_constant_s", c.sim.vehicle.time_constant_s},
                  {"initial_speed_kmh", c.sim.vehicle.initial_speed_kmh},
                  {"initial_setpoint_kmh", c.sim.initial.setpoint_kmh}};
  const SignalParams& s = c.sim.signals;
  j["signals"] = {{"driver_gaze_y_sd_deg", s.driver_gaze_y_sd_deg},
                  {"driver_fixation_sd_ms", s.driver_fixation_sd_ms},
                  {"driver_pupil_sd_mm", s.driver_pupil_sd_mm},
                  {"driver_hr_sd_bpm", s.driver_hr_sd_bpm},
                  {"driver_sc_sd_us", s.driver_sc_sd_us},
                  {"fixation_cv", s.fixation_cv},
                  {"pupil_noise_mm", s.pupil_noise_mm},
                  {"hr_noise_bpm", s.hr_noise_bpm},
                  {"sc_noise_us", s.sc_noise_us},
                  {"speed_noise_kmh", s.speed_noise_kmh},
                  {"steering_sd_deg", s.steering_sd_deg},
                  {"lane_offset_sd_m", s.lane_offset_sd_m},
                  {"eye_dropout", s.eye_dropout},
                  {"cardiac_dropout", s.cardiac_dropout},
                  {"eda_dropout", s.eda_dropout},
                  {"vehicle_dropout", s.vehicle_dropout}};
  return j;
}

}  // namespace safescad::monitor
