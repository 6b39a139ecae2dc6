// The plain-value parts of safescad-adapt (adapt/include/safescad/adapt/process.hpp): its
// configuration is strict and documented (the shipped adapt.toml parses to the defaults),
// the state file round-trips the estimate exactly and a damaged one is refused with a
// message naming it, and the input tracker counts what the estimator should count.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>

#include "safescad/adapt/process.hpp"
#include "safescad/result.hpp"
#include "safescad/synth/spec.hpp"

using namespace safescad;
using namespace safescad::adapt;

namespace {
std::string tmp_dir() {
  const std::string d = ::testing::TempDir() + "adapt-process-" + std::to_string(::getpid());
  std::filesystem::create_directories(d);
  return d;
}
std::string write(const std::string& name, const std::string& text) {
  const std::string p = tmp_dir() + "/" + name;
  std::ofstream(p) << text;
  return p;
}
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}
const synth::Spec& spec() {
  static const synth::Spec s = synth::load_spec_file(synth::default_spec_path());
  return s;
}
}  // namespace

TEST(AdaptConfig, ShippedFileIsTheDefaults) {
  const AdaptProcessConfig d = load_adapt_config("");
  const AdaptProcessConfig f = load_adapt_config(std::string(SAFESCAD_SOURCE_DIR) + "/deploy/config/adapt.toml");
  EXPECT_EQ(f.publish_interval_s, d.publish_interval_s);
  EXPECT_EQ(f.save_interval_s, d.save_interval_s);
  EXPECT_EQ(f.input_silence_s, d.input_silence_s);
  EXPECT_EQ(f.report_settle_s, d.report_settle_s);
  EXPECT_EQ(d.report_settle_s, 4);
  EXPECT_EQ(f.adapter.check_interval_s, d.adapter.check_interval_s);
  EXPECT_EQ(f.adapter.estimator.prior_weight_s, d.adapter.estimator.prior_weight_s);
  EXPECT_EQ(f.adapter.estimator.credible_level, d.adapter.estimator.credible_level);
  EXPECT_EQ(f.adapter.estimator.speeds, d.adapter.estimator.speeds);
  EXPECT_EQ(f.adapter.estimator.factor_prior_events, d.adapter.estimator.factor_prior_events);
  EXPECT_EQ(f.adapter.deviation.margin, d.adapter.deviation.margin);
  EXPECT_EQ(f.adapter.deviation.min_events, d.adapter.deviation.min_events);
  EXPECT_EQ(f.adapter.deviation.min_exposure_s, d.adapter.deviation.min_exposure_s);
  EXPECT_EQ(f.adapter.resynth.population, d.adapter.resynth.population);
  EXPECT_EQ(f.adapter.resynth.generations, d.adapter.resynth.generations);
  EXPECT_EQ(f.adapter.resynth.local_steps, d.adapter.resynth.local_steps);
  EXPECT_EQ(f.adapter.resynth.min_risk_improvement, d.adapter.resynth.min_risk_improvement);
  EXPECT_EQ(f.adapter.resynth.max_nuisance_increase, d.adapter.resynth.max_nuisance_increase);
  EXPECT_EQ(f.adapter.resynth.max_progress_loss, d.adapter.resynth.max_progress_loss);
  EXPECT_TRUE(std::isnan(f.adapter.resynth.choice.max_nuisance));
  EXPECT_EQ(d.publish_interval_s, 60);
  EXPECT_EQ(d.adapter.deviation.min_events, 20);
  EXPECT_TRUE(f.state_file.empty());
}

TEST(AdaptConfig, ValuesAreRead) {
  const auto c = load_adapt_config(write(
      "ok.toml",
      "publish_interval_s = 5\nreport_settle_s = 2.5\nstate_file = \"/x/s.json\"\n[estimator]\nprior_weight_s = 30\n"
      "speeds = \"separate\"\n[deviation]\nmin_events = 4\nmargin = 1.2\n"
      "[resynthesis]\npopulation = 40\nmax_risk = 900\n"));
  EXPECT_EQ(c.publish_interval_s, 5);
  EXPECT_EQ(c.report_settle_s, 2.5);
  EXPECT_EQ(c.state_file, "/x/s.json");
  EXPECT_EQ(c.adapter.estimator.prior_weight_s, 30);
  EXPECT_EQ(c.adapter.estimator.speeds, SpeedPooling::separate);
  EXPECT_EQ(c.adapter.deviation.min_events, 4);
  EXPECT_EQ(c.adapter.deviation.margin, 1.2);
  EXPECT_EQ(c.adapter.resynth.population, 40);
  EXPECT_EQ(c.adapter.resynth.choice.max_risk, 900);
}

TEST(AdaptConfig, BadValuesNameTheKeyAndValue) {
  const std::string unknown = error_of([] { load_adapt_config(write("u.toml", "[deviation]\nmin_event = 3\n")); });
  EXPECT_NE(unknown.find("min_event"), std::string::npos) << unknown;
  const std::string zero = error_of([] { load_adapt_config(write("z.toml", "[estimator]\nprior_weight_s = 0\n")); });
  EXPECT_NE(zero.find("prior_weight_s"), std::string::npos) << zero;
  EXPECT_NE(zero.find("z.toml"), std::string::npos) << zero;
  const std::string margin = error_of([] { load_adapt_config(write("m.toml", "[deviation]\nmargin = 0.5\n")); });
  EXPECT_NE(margin.find("margin"), std::string::npos) << margin;
  EXPECT_NE(margin.find("0.5"), std::string::npos) << margin;
  const std::string speeds = error_of([] { load_adapt_config(write("s.toml", "[estimator]\nspeeds = \"fast\"\n")); });
  EXPECT_NE(speeds.find("speeds"), std::string::npos) << speeds;
  EXPECT_NE(speeds.find("fast"), std::string::npos) << speeds;
  const std::string type = error_of([] { load_adapt_config(write("t.toml", "publish_interval_s = \"often\"\n")); });
  EXPECT_NE(type.find("publish_interval_s"), std::string::npos) << type;
  const std::string settle = error_of([] { load_adapt_config(write("r.toml", "report_settle_s = -1\n")); });
  EXPECT_NE(settle.find("report_settle_s"), std::string::npos) << settle;
  EXPECT_NE(settle.find("-1"), std::string::npos) << settle;
  const std::string missing = error_of([] { load_adapt_config(tmp_dir() + "/nosuch.toml"); });
  EXPECT_NE(missing.find("nosuch.toml"), std::string::npos) << missing;
}

TEST(AdaptState, RoundTripsTheEstimateExactly) {
  AdapterConfig ac;
  Adapter a(spec(), default_table(), ac);
  InputTracker in(a, spec().dims);
  in.on_level(0, 0);
  in.on_level(100.5, 1);
  in.on_command(130.25, 0b10, 1, false);
  in.on_level(170, 2);
  in.on_level(171.125, 0);
  in.on_silence();
  AdaptState s;
  s.spec_id = spec().id;
  s.counts = a.estimator().counts();
  s.reference = spec();
  s.reference.id = "default-instance+est3";
  s.reference.driver[1] = synth::number(0.123456789);
  s.resyntheses = 3;
  s.running = default_table();
  s.tables_published = 2;
  const std::string p = tmp_dir() + "/state.json";
  save_state_file(s, p);
  EXPECT_FALSE(std::filesystem::exists(p + ".tmp"));
  const auto back = load_state_file(p, spec());
  ASSERT_TRUE(back);
  EXPECT_EQ(back->counts.n, s.counts.n);
  EXPECT_EQ(back->counts.exposure, s.counts.exposure);
  EXPECT_EQ(back->counts.observed_seconds, 171.125);
  EXPECT_EQ(back->counts.changes, 3);
  EXPECT_EQ(back->reference.id, "default-instance+est3");
  EXPECT_EQ(back->reference.driver[1].value, 0.123456789);
  EXPECT_EQ(back->resyntheses, 3);
  EXPECT_EQ(back->tables_published, 2u);
  ASSERT_TRUE(back->running);
  EXPECT_EQ(back->running->sha256, default_table().sha256);

  Adapter b(spec(), default_table(), ac);
  b.restore(back->counts, back->reference, back->resyntheses);
  const auto ea = a.estimator().estimates(), eb = b.estimator().estimates();
  ASSERT_EQ(ea.size(), eb.size());
  for (size_t i = 0; i < ea.size(); ++i) {
    EXPECT_EQ(ea[i].n, eb[i].n);
    EXPECT_EQ(ea[i].exposure, eb[i].exposure);
    EXPECT_EQ(ea[i].mean, eb[i].mean);
    EXPECT_EQ(ea[i].upper, eb[i].upper);
  }
  EXPECT_EQ(b.reference().id, "default-instance+est3");
  EXPECT_EQ(b.resyntheses(), 3);
  EXPECT_FALSE(load_state_file(tmp_dir() + "/absent.json", spec()));
}

TEST(AdaptState, DamagedOrForeignFilesAreRefusedByName) {
  const auto msg = [](const std::string& name, const std::string& text) {
    const std::string p = write(name, text);
    return error_of([&] { load_state_file(p, spec()); });
  };
  const std::string truncated = msg("trunc.json", "{\"format\": \"safescad-adapt-state\", \"n\": [1, 2");
  EXPECT_NE(truncated.find("trunc.json"), std::string::npos) << truncated;
  EXPECT_NE(truncated.find("not valid JSON"), std::string::npos) << truncated;
  EXPECT_NE(truncated.find("refusing to start"), std::string::npos) << truncated;
  EXPECT_NE(msg("fmt.json", "{\"format\": \"other\"}").find("'format'"), std::string::npos);

  AdapterConfig ac;
  Adapter a(spec(), default_table(), ac);
  AdaptState s;
  s.spec_id = spec().id;
  s.counts = a.estimator().counts();
  s.reference = spec();
  std::string good = state_to_json(s);
  std::string foreign = good;
  const std::string key = "\"spec_id\": \"default-instance\"";
  ASSERT_NE(foreign.find(key), std::string::npos) << foreign;
  foreign.replace(foreign.find(key), key.size(), "\"spec_id\": \"other-spec\"");
  const std::string f = msg("foreign.json", foreign);
  EXPECT_NE(f.find("other-spec"), std::string::npos) << f;
  std::string neg = good;
  neg.replace(neg.find("\"changes\": 0"), 12, "\"changes\": \"x\"");
  EXPECT_NE(msg("neg.json", neg).find("'changes'"), std::string::npos);
  // Counts are integers in the file: no silent conversion of 1e300 or 2.5.
  std::string huge = good;
  huge.replace(huge.find("\"changes\": 0"), 12, "\"changes\": 1e300");
  const std::string h = msg("huge.json", huge);
  EXPECT_NE(h.find("'changes' must be an integer"), std::string::npos) << h;
  std::string frac = good;
  frac.replace(frac.find("\"n\": [\n  0"), 10, "\"n\": [\n  2.5");
  const std::string fr = msg("frac.json", frac);
  EXPECT_NE(fr.find("'n'[0] must be an integer"), std::string::npos) << fr;
  std::string minus = good;
  minus.replace(minus.find("\"resyntheses\": 0"), 16, "\"resyntheses\": -3");
  EXPECT_NE(msg("minus.json", minus).find("'resyntheses' must be an integer in [0,"), std::string::npos);
  // A file that parses but whose counts do not fit the estimator: restore() says so.
  auto shaped = s;
  shaped.counts.n.pop_back();
  EXPECT_NE(error_of([&] { a.restore(shaped.counts, spec(), 0); }).find("change cells"), std::string::npos);
  shaped = s;
  shaped.counts.changes = 5;
  EXPECT_NE(error_of([&] { a.restore(shaped.counts, spec(), 0); }).find("sum of the change counts"), std::string::npos);
  shaped = s;
  shaped.counts.exposure[0] = -1;
  EXPECT_NE(error_of([&] { a.restore(shaped.counts, spec(), 0); }).find("exposure 0"), std::string::npos);
  // the file is left as it was
  std::ifstream in(tmp_dir() + "/trunc.json");
  const std::string kept((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(kept, "{\"format\": \"safescad-adapt-state\", \"n\": [1, 2");
}

TEST(InputTracker, CountsChangesUnderTheCombinationInForce) {
  AdapterConfig ac;
  Adapter a(spec(), default_table(), ac);
  InputTracker in(a, spec().dims);
  in.on_command(0, 0, 0, false);  // before any level: remembered only
  EXPECT_FALSE(in.observing());
  in.on_level(10, 0);                 // A from 10 s under combination 0
  in.on_level(10.1, 0);               // same level: nothing new
  in.on_level(40, 1);                 // A->S under alerts 00
  in.on_command(50, 0b10, 0, false);  // acoustic on at 50 s
  in.on_level(60, 0);                 // S->A under alerts 10
  in.on_level(70, -1);                // unknown: interrupted at 70
  EXPECT_FALSE(in.observing());
  in.on_level(100, 2);                                // afresh: no change counted across the gap
  in.on_command(110, 0, 0, true);                     // MRM: outside the model
  in.on_level(120, 0);                                // not counted while the MRM lasts
  in.on_command(130, 0, 0, false);                    // MRM over: observation resumes in A under 00
  in.on_level(150, 1);                                // A->S under 00
  in.on_silence();                                    // interrupted at 150
  EXPECT_FALSE(in.on_command(160, 0b100, 0, false));  // out of range
  EXPECT_FALSE(in.on_command(160, 0, 2, false));
  const RateEstimator& e = a.estimator();
  EXPECT_EQ(e.observed_changes(), 3);
  EXPECT_EQ(e.estimate(0, 1, 0, 0).n, 2);
  EXPECT_EQ(e.estimate(1, 0, 0b10, 0).n, 1);
  // A under 00: 10..40 and 130..150; S under 00: 40..50; S under 10: 50..60; A under 10: 60..70; I under 10: 100..110
  EXPECT_DOUBLE_EQ(e.estimate(0, 1, 0, 0).exposure, 50);
  EXPECT_DOUBLE_EQ(e.estimate(1, 0, 0, 0).exposure, 10);
  EXPECT_DOUBLE_EQ(e.estimate(1, 0, 0b10, 0).exposure, 10);
  EXPECT_DOUBLE_EQ(e.estimate(0, 1, 0b10, 0).exposure, 10);
  EXPECT_DOUBLE_EQ(e.estimate(2, 0, 0b10, 0).exposure, 10);  // acoustic still on from 50 s
  EXPECT_DOUBLE_EQ(e.observed_seconds(), 90);
  EXPECT_EQ(in.interruptions(), 3u);
}

TEST(InputTracker, StampsFromTwoClocksNeverGoBackwards) {
  AdapterConfig ac;
  Adapter a(spec(), default_table(), ac);
  InputTracker in(a, spec().dims);
  in.on_level(10, 0);
  in.on_command(9.99, 0b01, 0, false);  // stamped a little earlier by another process
  in.on_level(20, 1);
  EXPECT_EQ(a.estimator().estimate(0, 1, 0b01, 0).n, 1);
  EXPECT_DOUBLE_EQ(in.fed_until(), 20);
}

TEST(AdapterRestart, RestoredEvidenceTriggersAndANewRunningTableCancelsTheSearch) {
  AdapterConfig ac;
  ac.resynth.population = 2000;  // long enough to be still running when cancelled
  ac.resynth.generations = 2000;
  Adapter a(spec(), default_table(), ac);
  EstimatorCounts c = a.estimator().counts();
  ASSERT_TRUE(c.pooled);
  // A->I without alert (1/7200 shipped): 100 changes in 10,000 s in A without alert.
  c.n[static_cast<size_t>((0 * 3 + 2) * 4 + 0)] = 100;
  c.exposure[0] = 10000;
  c.observed_seconds = 10000;
  c.changes = 100;
  a.restore(c, spec(), 4);
  EXPECT_FALSE(a.poll(10000));
  ASSERT_TRUE(a.busy());
  ASSERT_GE(a.log().size(), 2u);
  EXPECT_EQ(a.log()[0].what, "deviation");
  EXPECT_NE(a.log()[0].reason.find("A->I alerts 00: n 100"), std::string::npos) << a.log()[0].reason;
  EXPECT_NE(a.log()[1].reason.find("default-instance+est5"), std::string::npos)
      << a.log()[1].reason;  // numbering continues
  ControllerTable t = default_table();
  t.id = "operator";
  t.version = 5;
  seal(t);
  a.replace_running(10001, t);
  EXPECT_FALSE(a.busy());
  EXPECT_EQ(a.log().back().what, "cancelled");
  EXPECT_EQ(a.running().version, 5u);
  EXPECT_THROW(a.restore(c, spec(), -1), std::invalid_argument);
}

// A table becomes the running one only once a plan carries it; older candidates go then.
TEST(TableCandidates, RunningOnlyOnceAPlanCarriesIt) {
  auto table = [](const std::string& id, uint32_t v) {
    ControllerTable t = default_table();
    t.id = id;
    t.version = v;
    seal(t);
    return t;
  };
  TableCandidates c;
  EXPECT_TRUE(c.known({"anything", 1}, 1));  // not newer than the running table (v1)
  EXPECT_FALSE(c.known({"operator", 2}, 1));
  c.offer(table("operator", 2), false);
  c.offer(table("adapted", 3), true);
  EXPECT_TRUE(c.known({"operator", 2}, 1));
  EXPECT_EQ(c.size(), 2u);
  // A plan naming a table never offered (the planner's own, or one refused here): nothing.
  EXPECT_FALSE(c.on_plan({"elsewhere", 5}).has_value());
  EXPECT_EQ(c.size(), 2u);
  // The planner runs ours: confirmed as ours, and every candidate up to v3 is dropped.
  const auto ours = c.on_plan({"adapted", 3});
  ASSERT_TRUE(ours.has_value());
  EXPECT_TRUE(ours->ours);
  EXPECT_EQ(ours->table.version, 3u);
  EXPECT_EQ(c.size(), 0u);
  // One seen on the topic and then run by the planner is adopted, not ours.
  c.offer(table("operator", 4), false);
  const auto adopted = c.on_plan({"operator", 4});
  ASSERT_TRUE(adopted.has_value());
  EXPECT_FALSE(adopted->ours);
}
