// safescad-monitor: publishes SensorSample at a fixed journey-time rate from the configured
// source (built-in simulator or CSV replay), learns the active alerts/speed from
// ActuatorCommand, and keeps the journey account (it is the only stage that knows the truth).
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <limits>
#include <memory>
#include <optional>

#include "safescad/config.hpp"
#if SAFESCAD_HAVE_CAMERA
#include "safescad/monitor/camera_source.hpp"
#endif
#include "safescad/monitor/config.hpp"
#include "safescad/monitor/source.hpp"
#include "safescad/stage.hpp"
#include "safescad/topic_health.hpp"
#include "safescad/topics.hpp"

using namespace safescad;
using namespace safescad::monitor;

namespace {

constexpr intptr_t kTagCommand = 1;
constexpr intptr_t kTagShutdown = 2;

int run(int argc, char** argv, ShutdownSignal& shutdown) {
  CLI::App app{
      "safescad-monitor: sensor stage of the Safe-SCAD loop (simulated driver and vehicle, CSV replay, or a camera)"};
  CommonOptions common;
  add_common_options(app, common);
  std::string source, replay, record, script, video, features_out;
  int device = -1;
  double rate = 0, journey = 0;
  uint64_t seed = 0;
  auto* o_source =
      app.add_option("--source", source, "sensor source: sim (built-in simulator, default), replay or camera")
          ->check(CLI::IsMember({"sim", "replay", "camera"}));
  auto* o_replay =
      app.add_option("--replay", replay,
                     "CSV drive to replay (with --source replay; with camera: the non-camera fields; docs/monitor.md)");
  auto* o_device = app.add_option("--device", device, "camera: V4L2 device index N (/dev/videoN; needs --time-scale 1)")
                       ->check(CLI::Range(0, 255));
  auto* o_video =
      app.add_option("--video", video, "camera: a video file, played at its own frame rate on the journey clock");
  auto* o_features = app.add_option("--features-out", features_out,
                                    "camera: write every derived sample to this CSV file (the replay format)");
  auto* o_record = app.add_option("--record", record, "write every published sample to this CSV file");
  auto* o_rate = app.add_option("--rate", rate, "sample rate in journey-time Hz (default 10)");
  auto* o_journey =
      app.add_option("--journey", journey, "journey length in journey seconds; 0: until stopped (default 14400)");
  auto* o_seed = app.add_option("--seed", seed, "simulator seed (driver path, driver traits, noise)");
  auto* o_script = app.add_option("--driver-script", script,
                                  "force the hidden level instead of the CTMC: \"0:A,10:S,30:I\" (journey s:level)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "safescad-monitor: %s\n", e.what());
    return 2;
  }
  validate_common_options(common);
  ConfigReader reader = ConfigReader::from_file(common.config_path);
  MonitorConfig cfg = load_monitor_config(reader);
  if (*o_source) cfg.source = source;
  if (*o_replay) cfg.replay_path = replay;
  if (*o_record) cfg.record_path = record;
  if (*o_rate) cfg.sim.rate_hz = rate;
  if (*o_journey) cfg.journey_s = journey;
  if (*o_seed) cfg.sim.seed = seed;
  if (*o_script) cfg.sim.script = parse_driver_script(script).value_or_throw();
  if (*o_device) cfg.camera.device = device, cfg.camera.video.clear();
  if (*o_video) cfg.camera.video = video, cfg.camera.device = *o_device ? device : -1;
  if (*o_features) cfg.camera.features_out = features_out;
  cfg.camera.stop_at_video_end = cfg.journey_s == 0;
  validate_monitor_config(cfg);
  if (cfg.source == "camera" && cfg.camera.device >= 0 && common.time_scale != 1.0)
    throw StartupError("--device: a live camera runs in real time; --time-scale must be 1, not " +
                       std::to_string(common.time_scale));

  init_logging("safescad-monitor", common.log_level);
  spdlog::info("domain {}, vehicle {}, time scale {}, config {}", common.domain, common.vehicle, common.time_scale,
               common.config_path.empty() ? "<built-in defaults>" : common.config_path);
  spdlog::info("effective configuration: {}", describe(cfg).dump());

  // The camera's frames are dropped when they fall behind the journey clock, which starts
  // after the DDS set-up below: the source reads it through this pointer.
  const ScaledClock* journey_clock = nullptr;
  auto now = [&journey_clock]() -> int64_t { return journey_clock ? journey_clock->now_ns() : 0; };
  std::unique_ptr<SensorSource> src;
  if (cfg.source == "sim" || (cfg.source == "camera" && cfg.replay_path.empty()))
    src = std::make_unique<SimSource>(cfg.sim);
  else
    src = std::make_unique<ReplaySource>(cfg.replay_path, cfg.sim.rewards);
  if (cfg.source == "camera") {
#if SAFESCAD_HAVE_CAMERA
    auto frames = cfg.camera.device >= 0 ? open_device(cfg.camera.device, cfg.camera.width, cfg.camera.height, now)
                                         : open_video(cfg.camera.video);
    spdlog::info("camera: {} at {:.3f} fps; loading {}", frames->describe(), frames->fps(), cfg.camera.face.landmarks);
    src = std::make_unique<CameraSource>(cfg.camera, std::move(frames), std::move(src),
                                         load_landmark_model(cfg.camera.face.landmarks), now);
#else
    (void)now;
    throw StartupError(
        "source camera: this safescad-monitor was built without the camera source (OpenCV and dlib "
        "were not installed when it was built: scripts/setup.sh --test installs them, then rebuild)");
#endif
  }
  std::optional<CsvWriter> rec;
  if (!cfg.record_path.empty()) rec.emplace(cfg.record_path);

  dds::Participant pp(common.domain);
  dds::Topic<msg::SensorSample> sensor_topic(pp);
  dds::Topic<msg::ActuatorCommand> command_topic(pp);
  using SensorTraits = dds::TopicTraits<msg::SensorSample>;
  using CommandTraits = dds::TopicTraits<msg::ActuatorCommand>;
  const dds::QosSettings sensor_qos = stream_qos_settings(common.time_scale);
  dds::Writer<msg::SensorSample> writer(pp, sensor_topic, dds::Qos(SensorTraits::profile, sensor_qos));
  dds::Reader<msg::ActuatorCommand> commands(pp, command_topic, dds::Qos(CommandTraits::profile, event_qos_settings()));
  spdlog::info("{}: {}", SensorTraits::name, dds::to_string(dds::describe(SensorTraits::profile, sensor_qos)));
  dds::WaitSet ws(pp);
  ws.attach(commands, kTagCommand);
  shutdown.attach(pp, ws, kTagShutdown);
  const ScaledClock clock = make_clock(common);  // after the DDS set-up: journey time 0 is "ready"
  journey_clock = &clock;

  StageCounters counters;
  TopicCounters& sent = counters[SensorTraits::name];
  TopicCounters& recv = counters[CommandTraits::name];
  SequenceTracker seq;
  Stamper stamper;
  const int64_t end_ns = cfg.journey_s > 0 ? seconds_to_ns(cfg.journey_s) : std::numeric_limits<int64_t>::max();
  int64_t floor_ns = 0;  // journey time up to which the source has been advanced
  WriteAccount sent_account(SensorTraits::name, sent);
  ReaderHealth command_health(CommandTraits::name, recv);
  ReadAccount command_read(CommandTraits::name, recv);

  auto drain_commands = [&] {
    take_counted(commands, command_read, [&](const msg::ActuatorCommand& c, const dds_sample_info_t& info) {
      if (from_bounded(c.vehicle_id) != common.vehicle) return;  // another vehicle's loop
      ++recv.received;
      seq.observe(commands.writer_id(info), c.stamp.seq, recv);
      auto parsed = command_from_message(c, cfg.alerts, cfg.speeds);
      if (!parsed) {
        ++recv.rejected;
        spdlog::error("rejected: {}", parsed.error().message);
        return;
      }
      const Command cmd = parsed.value();
      floor_ns = std::max(floor_ns, std::min(clock.now_ns(), end_ns));
      src->on_command(floor_ns, cmd);
      spdlog::debug("command seq {} at {:.3f} s: alerts {}, speed level {}, set-point {} km/h{}", c.stamp.seq,
                    ns_to_seconds(floor_ns), alert_key(c.alerts, cfg.alerts), c.speed_level, c.speed_setpoint_kmh,
                    c.mrm ? ", MRM" : "");
    });
    take_health(commands, command_health);
  };

  // More than a sample period late (a restart into a running journey): skip ahead rather
  // than publish a burst of stale samples. Without --epoch-ns the clock starts just above.
  if (const int64_t start = clock.now_ns(); start > static_cast<int64_t>(1e9 / cfg.sim.rate_hz)) {
    spdlog::warn("the journey clock is already at {:.3f} s: starting there (earlier samples are skipped)",
                 ns_to_seconds(start));
    src->start_at(std::min(start, end_ns));
    floor_ns = std::min(start, end_ns);
  }
  const auto wall_start = std::chrono::steady_clock::now();
  std::string end_reason = "journey end";
  msg::SensorSample m{};
  copy_bounded(m.vehicle_id, common.vehicle);
  for (;;) {
    if (shutdown.requested()) {
      end_reason = "signal";
      break;
    }
    const std::optional<int64_t> next = src->next_sample_ns();
    if (!next) {
      end_reason = cfg.source == "camera" ? "video end" : "replay end";
      break;
    }
    const int64_t due = std::min(*next, end_ns);
    const int64_t now = clock.now_ns();
    if (now < due) {
      // Wait for the next sample time, waking at once for commands or a shutdown.
      ws.wait(std::max<int64_t>(clock.to_real_ns(due - now), 0));
      drain_commands();
      continue;
    }
    drain_commands();
    if (*next >= end_ns) break;  // journey end reached
    const Sample s = src->take_sample();
    floor_ns = std::max(floor_ns, s.t_ns);
    to_message(s, m);
    m.stamp = stamper.next(s.t_ns);
    write_counted(writer, m, sent_account);
    if (rec) rec->write(s);
  }
  const int64_t final_ns = end_reason == "journey end" ? end_ns : std::max(floor_ns, std::min(clock.now_ns(), end_ns));
  src->finish(final_ns);
  if (rec) rec->flush();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();

  nlohmann::json extra;
  extra["journey"] = src->journey().to_json();
  extra["source"] = std::string(src->name());
  extra[std::string(src->name())] = src->stats();
  extra["end"] = end_reason;
  extra["wall_seconds"] = wall_s;
  extra["samples_per_wall_s"] = wall_s > 0 ? static_cast<double>(sent.sent) / wall_s : 0.0;
  write_stats_file(common.stats_path, "monitor", counters, extra);
  log_counters(counters);
  spdlog::info(
      "stopped ({}) at journey {:.3f} s: {} samples sent ({} failed), {} commands received ({} lost, {} rejected); "
      "journey {}",
      end_reason, ns_to_seconds(final_ns), sent.sent, sent.send_failures, recv.received, recv.lost, recv.rejected,
      extra["journey"].dump());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  ShutdownSignal shutdown;  // first: every later thread inherits the blocked signal mask
  try {
    return run(argc, argv, shutdown);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-monitor: %s\n", e.what());
    return 2;
  }
}
