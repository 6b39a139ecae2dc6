// The monitor node: publishes SensorSample at a fixed journey-time rate from the configured
// source (built-in simulator, CSV replay, or the camera fused with either), learns the
// active alerts/speed from ActuatorCommand, and keeps the journey account (it is the only
// stage that knows the truth).
#include "safescad/monitor/node.hpp"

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

namespace safescad::monitor {
namespace {
constexpr intptr_t kTagCommand = 1;
constexpr intptr_t kTagShutdown = 2;
}  // namespace

int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown) {
  ConfigReader reader = ConfigReader::from_file(common.config_path);
  MonitorConfig cfg = load_monitor_config(reader);
  if (o.source) cfg.source = *o.source;
  if (o.replay) cfg.replay_path = *o.replay;
  if (o.record) cfg.record_path = *o.record;
  if (o.rate_hz) cfg.sim.rate_hz = *o.rate_hz;
  if (o.journey_s) cfg.journey_s = *o.journey_s;
  if (o.seed) cfg.sim.seed = *o.seed;
  if (o.driver_script) cfg.sim.script = parse_driver_script(*o.driver_script).value_or_throw();
  if (o.device) cfg.camera.device = *o.device, cfg.camera.video.clear();
  if (o.video) cfg.camera.video = *o.video, cfg.camera.device = o.device ? *o.device : -1;
  if (o.features_out) cfg.camera.features_out = *o.features_out;
  cfg.camera.stop_at_video_end = cfg.journey_s == 0;
  validate_monitor_config(cfg);
  if (cfg.source == "camera" && cfg.camera.device >= 0 && common.time_scale != 1.0)
    throw StartupError("--device: a live camera runs in real time; --time-scale must be 1, not " +
                       std::to_string(common.time_scale));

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

}  // namespace safescad::monitor
