// The analyse node: subscribes to SensorSample, runs the configured analyser over a sliding
// window of samples and publishes one Attentiveness per sample (UNKNOWN while the sensor
// stream is stale). The logic is analyse::Pipeline (pipeline.hpp).
#include "safescad/analyse/node.hpp"

#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/pipeline.hpp"
#include "safescad/config.hpp"
#include "safescad/dds.hpp"
#include "safescad/stage.hpp"
#include "safescad/stage_loop.hpp"
#include "safescad/stats.hpp"
#include "safescad/topic_health.hpp"
#include "safescad/topics.hpp"

namespace safescad::analyse {
int run_node(const CommonOptions& common, const NodeOptions& o, ShutdownSignal& shutdown) {
  const analyse::AnalyserRegistry registry = analyse::builtin_registry();
  const std::string& analyser_name = o.analyser;

  ConfigReader cfg = ConfigReader::from_file(common.config_path);
  analyse::LoadedConfig loaded = analyse::load_config(cfg, registry, analyser_name);
  // The configured thresholds are journey time; at high time scales they get a real-time
  // floor (topics.hpp), since below a few ms of wall time scheduling jitter alone trips them.
  analyse::StageSettings settings = loaded.stage;
  settings.staleness_s = effective_staleness_s(settings.staleness_s, common.time_scale);
  settings.unknown_period_s = effective_staleness_s(settings.unknown_period_s, common.time_scale);
  const analyse::ConfiguredAnalyser& chosen = loaded.analysers.at(settings.analyser);
  std::unique_ptr<analyse::Analyser> analyser = chosen.make();

  ScaledClock clock = make_clock(common);
  spdlog::info("effective configuration ({}): {}", cfg.where(), analyse::describe(settings));
  spdlog::info("analyser {} ({}), model {}: {}", analyser->name(), registry.summary(settings.analyser),
               analyser->model_version(), chosen.description);
  spdlog::info("domain {}, vehicle {}, time scale {}, epoch {} ns", common.domain, common.vehicle, common.time_scale,
               clock.epoch_wall_ns());

  dds::Participant pp(common.domain);
  dds::Topic<msg::SensorSample> sensor_topic(pp);
  dds::Topic<msg::Attentiveness> att_topic(pp);
  dds::QosSettings sensor_qos = stream_qos_settings(common.time_scale);
  sensor_qos.depth = settings.sensor_queue_depth;
  const dds::QosProfile sensor_profile = dds::TopicTraits<msg::SensorSample>::profile;
  const dds::QosProfile att_profile = dds::TopicTraits<msg::Attentiveness>::profile;
  const dds::QosSettings att_qos = stream_qos_settings(common.time_scale);
  dds::Reader<msg::SensorSample> reader(pp, sensor_topic, dds::Qos(sensor_profile, sensor_qos));
  dds::Writer<msg::Attentiveness> writer(pp, att_topic, dds::Qos(att_profile, att_qos));
  spdlog::info("{}: {}", sensor_topic.name(), dds::to_string(dds::describe(sensor_profile, sensor_qos)));
  spdlog::info("{}: {}", att_topic.name(), dds::to_string(dds::describe(att_profile, att_qos)));

  StageLoop loop(pp, shutdown, common.dispatch == "listener");
  loop.listen(reader);

  StageCounters counters;
  TopicCounters& sc = counters[sensor_topic.name()];
  TopicCounters& ac = counters[att_topic.name()];
  SequenceTracker seqs;
  analyse::Pipeline pipe(settings, std::move(analyser), common.vehicle, clock.now_ns());
  int32_t writers_alive = -1;
  WriteAccount att_account(att_topic.name(), ac);
  ReaderHealth sensor_health(sensor_topic.name(), sc);
  ReadAccount sensor_read(sensor_topic.name(), sc);
  auto publish = [&](const msg::Attentiveness& m) { write_counted(writer, m, att_account); };

  loop.run([&] {
    take_counted(reader, sensor_read, [&](const msg::SensorSample& s, const dds_sample_info_t& info) {
      ++sc.received;
      if (seqs.observe(reader.writer_id(info), s.stamp.seq, sc) == SequenceTracker::Verdict::Duplicate) return;
      if (auto m = pipe.on_sample(s, clock.now_ns())) publish(*m);
    });
    const dds::ReaderEvents ev = take_health(reader, sensor_health);
    if (ev.writers_alive != writers_alive) {
      spdlog::info("{}: {} live writer(s), {} matched", sensor_topic.name(), ev.writers_alive, ev.matched);
      writers_alive = ev.writers_alive;
    }
    if (auto m = pipe.on_tick(clock.now_ns())) publish(*m);
    // Sleep until a sample arrives or until the stream would become stale.
    return std::clamp<int64_t>(clock.to_real_ns(pipe.time_to_next_tick_ns(clock.now_ns())), 100'000, 1'000'000'000);
  });

  const analyse::PipelineStats& st = pipe.stats();
  sc.rejected = st.samples_with_rejects;
  nlohmann::json extra = st.to_json();
  extra["analyser"] = std::string(pipe.analyser().name());
  extra["model_version"] = pipe.analyser().model_version();
  extra["feature_set_version"] = analyse::kFeatureSetVersion;
  extra["steps"] = loop.steps_json();
  write_stats_file(common.stats_path, "analyse", counters, extra);
  log_counters(counters);
  spdlog::info(
      "stopped: {} samples, published A {} S {} I {} unknown {}, {} level changes, processing median {} ns p99 {} ns",
      st.samples, st.published[0], st.published[1], st.published[2], st.published[3], st.level_changes,
      st.processing.quantile(0.5), st.processing.quantile(0.99));
  return 0;
}

}  // namespace safescad::analyse
