// The adaptation loop end to end on simulated drivers: a drifting driver is detected and
// served with a table predicted better under the estimate (and, checked exactly, under the
// true rates); a driver matching the shipped instance triggers nothing; the swap rule never
// accepts a worse table; background runs are cancellable; bad configuration is rejected.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "safescad/adapt/adapter.hpp"
#include "safescad/adapt/simulate.hpp"
#include "safescad/synth/design_space.hpp"
#include "safescad/synth/evaluate.hpp"

using namespace safescad;
using namespace safescad::adapt;

namespace {
synth::Spec shipped() { return synth::load_spec_file(synth::default_spec_path()); }

// Drifts into inattention 3x faster (A -> I, S -> I) and recovers at half the rate (I -> A, I -> S).
synth::Spec drifting() {
  synth::Spec s = shipped();
  s.id = "drifting-driver";
  for (int k = 0; k < 8; ++k) {
    s.driver[static_cast<size_t>((0 * 3 + 2) * 8 + k)].value *= 3;
    s.driver[static_cast<size_t>((1 * 3 + 2) * 8 + k)].value *= 3;
    s.driver[static_cast<size_t>((2 * 3 + 0) * 8 + k)].value *= 0.5;
    s.driver[static_cast<size_t>((2 * 3 + 1) * 8 + k)].value *= 0.5;
  }
  return s;
}

std::array<double, 3> exact(const synth::Spec& s, const ControllerTable& t) {
  const synth::DesignSpace ds(s);
  synth::Evaluator ev(ds);
  return ev.evaluate(t.options).value;
}

struct LoopRun {
  double first_deviation = -1, swap = -1;
  std::optional<ControllerTable> table;
  std::optional<Outcome> outcome;
  std::vector<LogEntry> log;
  std::vector<std::array<double, 3>> journeys;  ///< accrued nuisance, progress, risk per 4 h journey
};
// Drives the loop in 60 s steps up to `hours` (stops at the first swap if `stop_at_swap`).
LoopRun drive(const synth::Spec& truth, double hours, uint64_t seed, bool stop_at_swap, bool adaptive = true) {
  AdapterConfig c;
  c.synchronous = true;
  Adapter ad(shipped(), default_table(), c);
  LoopSimulator sim(truth, seed);
  LoopRun r;
  ControllerTable running = default_table();
  while (sim.now() < hours * 3600) {
    if (std::fmod(sim.now(), 4 * 3600) < 1e-9) {
      if (sim.now() > 0) r.journeys.push_back(sim.accrued());
      ad.interrupt(sim.now());  // the car stops: no level change across journeys
      sim.new_journey();
    }
    sim.run(running, 60, [&](double t, int l, int k) { ad.observe(t, l, k); });
    if (!adaptive) continue;
    auto t = ad.poll(sim.now());
    if (r.first_deviation < 0)
      for (const auto& e : ad.log())
        if (e.what == "deviation") r.first_deviation = e.t;
    if (t) {
      r.swap = sim.now();
      running = *t;
      ad.swapped(*t);
      r.table = t;
      if (stop_at_swap) break;
    }
  }
  if (std::fmod(sim.now(), 4 * 3600) < 1e-9) r.journeys.push_back(sim.accrued());
  r.outcome = ad.last_outcome();
  r.log = ad.log();
  return r;
}
}  // namespace

TEST(Adaptation, DriftingDriverIsDetectedAndServedWithABetterTable) {
  const synth::Spec truth = drifting();
  const LoopRun r = drive(truth, 100, 7, true);
  for (const auto& e : r.log) std::printf("[%.0f s] %s: %s\n", e.t, e.what.c_str(), e.reason.c_str());
  ASSERT_GT(r.first_deviation, 0) << "not detected in 100 h";
  ASSERT_TRUE(r.table.has_value()) << "no table served in 100 h";
  std::printf("detected after %.1f h, served after %.1f h\n", r.first_deviation / 3600, r.swap / 3600);
  ASSERT_TRUE(r.outcome && r.outcome->accepted);
  const Outcome& o = *r.outcome;
  // Under the estimate: risk at least 1 % lower, nuisance at most 50 % higher, progress at most 1 % lower.
  EXPECT_LE(o.candidate[0], o.running[0] * 1.5);
  EXPECT_GE(o.candidate[1], o.running[1] * 0.99);
  EXPECT_LE(o.candidate[2], o.running[2] * 0.99);
  // The table: next version, names the adaptation, carries the estimated spec's id and its
  // predictions, and passes the normal validation.
  const ControllerTable& t = *r.table;
  EXPECT_EQ(t.version, default_table().version + 1);
  EXPECT_EQ(t.id, "adapted-v" + std::to_string(default_table().version + 1));
  EXPECT_EQ(t.spec_id.rfind("default-instance+est", 0), 0u) << t.spec_id;
  ASSERT_TRUE(t.objectives.has_value());
  EXPECT_DOUBLE_EQ(t.objectives->risk, o.candidate[2]);
  EXPECT_TRUE(static_cast<bool>(validate_for(t, default_table().dims)));
  // Under the true rates (exact evaluation), the new table is also the safer one.
  const auto shipped_true = exact(truth, default_table()), adapted_true = exact(truth, t);
  std::printf(
      "under the true rates: shipped nuisance %.2f progress %.3f risk %.1f; adapted nuisance %.2f progress %.3f risk "
      "%.1f\n",
      shipped_true[0], shipped_true[1], shipped_true[2], adapted_true[0], adapted_true[1], adapted_true[2]);
  EXPECT_LT(adapted_true[2], shipped_true[2]);
}

// A driver who matches the shipped instance: 4 drivers x 250 h (1,000 h of driving, a test
// every minute) and not one deviation, so no re-synthesis and no swap.
TEST(Adaptation, MatchingDriverTriggersNothing) {
  for (uint64_t seed : {11, 12, 13, 14}) {
    const LoopRun r = drive(shipped(), 250, seed, false);
    for (const auto& e : r.log) ADD_FAILURE() << "seed " << seed << " [" << e.t << " s] " << e.what << ": " << e.reason;
    EXPECT_FALSE(r.table.has_value());
  }
}

// The swap rule on its own: a poor running table (both alerts at full speed whatever the
// level) is replaced by one that meets every tolerance; against the shipped default (a
// 7,000 x 1,000 knee) under the shipped rates with the strict rule (no worse on anything, 1 %
// safer), whatever is decided, an accepted table satisfies the rule.
TEST(SwapRule, NeverAcceptsAWorseTable) {
  const synth::Spec s = shipped();
  ResynthConfig c;
  ControllerTable loud = default_table();
  loud.id = "loud";
  std::fill(loud.options.begin(), loud.options.end(), 6);
  seal(loud);
  const Outcome o = resynthesise(s, loud, c);
  ASSERT_TRUE(o.accepted) << o.reason;
  std::printf("loud table: %s\n", o.reason.c_str());
  EXPECT_LE(o.candidate[2], o.running[2] * 0.99);
  EXPECT_GE(o.candidate[1], o.running[1] * 0.99);
  EXPECT_LE(o.candidate[0], o.running[0] * 1.5);
  // Its predictions are exact: re-evaluating the table gives the same values.
  EXPECT_NEAR(exact(s, *o.table)[2], o.candidate[2], 1e-9 * o.candidate[2]);
  c.max_nuisance_increase = 0;
  c.max_progress_loss = 0;
  const Outcome k = resynthesise(s, default_table(), c);
  std::printf("shipped default under the shipped rates, strict rule: %s\n", k.reason.c_str());
  if (k.accepted) {
    EXPECT_LE(k.candidate[0], k.running[0] * (1 + 1e-9));
    EXPECT_GE(k.candidate[1], k.running[1] * (1 - 1e-9));
    EXPECT_LE(k.candidate[2], k.running[2] * 0.99);
  }
}

TEST(SwapRule, BackgroundRunMatchesSynchronousAndCancels) {
  const synth::Spec s = drifting();
  ResynthConfig c;
  c.population = 60;
  c.generations = 60;
  c.threads = 2;
  const Outcome sync = resynthesise(s, default_table(), c);
  BackgroundResynthesis bg(s, default_table(), c);
  const Outcome async = bg.wait();
  EXPECT_EQ(async.accepted, sync.accepted);
  ASSERT_TRUE(async.table && sync.table);
  EXPECT_EQ(async.table->options, sync.table->options);  // seeded: the same result on any thread
  // A large budget cancelled at once stops within a generation or so.
  c.population = 2000;
  c.generations = 2000;
  const auto t0 = std::chrono::steady_clock::now();
  {
    BackgroundResynthesis big(s, default_table(), c);
    big.cancel();
    const Outcome o = big.wait();
    std::printf("cancelled after %.3f s\n",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    EXPECT_TRUE(o.cancelled) << o.reason;
    EXPECT_FALSE(o.table.has_value());
  }
  {
    BackgroundResynthesis dropped(s, default_table(), c);  // destructor cancels and joins
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 10.0);
}

TEST(AdaptConfig, BadValuesRejectedWithClearErrors) {
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const synth::Spec s = shipped();
  auto resynth = [&](auto edit) {
    ResynthConfig c;
    edit(c);
    return message([&] { resynthesise(s, default_table(), c); });
  };
  EXPECT_NE(resynth([](ResynthConfig& c) { c.population = 1; }).find("population"), std::string::npos);
  EXPECT_NE(resynth([](ResynthConfig& c) { c.generations = 0; }).find("generations"), std::string::npos);
  EXPECT_NE(resynth([](ResynthConfig& c) { c.threads = 0; }).find("threads"), std::string::npos);
  EXPECT_NE(resynth([](ResynthConfig& c) { c.local_steps = -1; }).find("local_steps"), std::string::npos);
  EXPECT_NE(resynth([](ResynthConfig& c) { c.min_risk_improvement = 1; }).find("min_risk_improvement"),
            std::string::npos);
  EXPECT_NE(resynth([](ResynthConfig& c) { c.max_nuisance_increase = -0.1; }).find("max_nuisance_increase"),
            std::string::npos);
  EXPECT_NE(resynth([](ResynthConfig& c) { c.max_progress_loss = 1; }).find("max_progress_loss"), std::string::npos);
  EXPECT_NE(resynth([](ResynthConfig& c) { c.tolerance = 0.1; }).find("tolerance"), std::string::npos);
  EXPECT_NE(resynth([](ResynthConfig& c) { c.choice.max_risk = INFINITY; }).find("max_risk"), std::string::npos);
  AdapterConfig a;
  a.check_interval_s = 0;
  EXPECT_NE(message([&] { Adapter ad(s, default_table(), a); }).find("check_interval_s"), std::string::npos);
  a = {};
  a.estimator.factor_prior_events = -1;
  EXPECT_NE(message([&] { Adapter ad(s, default_table(), a); }).find("factor_prior_events"), std::string::npos);
  a = {};
  a.deviation.min_events = 0;
  EXPECT_NE(message([&] { Adapter ad(s, default_table(), a); }).find("min_events"), std::string::npos);
  // A running table that does not fit the spec.
  ControllerTable wrong = default_table();
  wrong.dims.alerts = 1;
  wrong.options.resize(static_cast<size_t>(wrong.dims.option_count()));
  seal(wrong);
  EXPECT_THROW(Adapter(s, wrong, {}), std::invalid_argument);
  EXPECT_THROW(resynthesise(s, wrong, {}), std::invalid_argument);
}

namespace {
struct Stat {
  double mean = 0, sd = 0;
  long n = 0;
};
Stat stat(const std::vector<double>& x) {
  Stat s;
  s.n = static_cast<long>(x.size());
  for (double v : x) s.mean += v / static_cast<double>(s.n);
  for (double v : x) s.sd += (v - s.mean) * (v - s.mean) / static_cast<double>(s.n - 1);
  s.sd = std::sqrt(s.sd);
  return s;
}
}  // namespace

// The measured result: 8 drifting drivers, each 100 h (25 journeys of 4 h) with the adaptive
// loop and, separately seeded, with the fixed shipped table. Measured per-journey risk (and
// the other two objectives) in the simulated loop, where the driver also moves during
// planning, not the model. Adaptive must be lower on risk by a Welch t > 4. The matching
// driver is covered by MatchingDriverTriggersNothing (no swap: the loops are identical).
TEST(Adaptation, MeasuredAdaptiveVsFixedOverJourneys) {
  const synth::Spec truth = drifting();
  std::array<std::vector<double>, 3> adaptive, fixed;
  std::vector<double> served;
  for (uint64_t seed = 100; seed < 108; ++seed) {
    const LoopRun a = drive(truth, 100, seed, false, true);
    const LoopRun f = drive(truth, 100, seed + 1000, false, false);
    ASSERT_EQ(a.journeys.size(), 25u);
    ASSERT_EQ(f.journeys.size(), 25u);
    for (const auto& j : a.journeys)
      for (int o = 0; o < 3; ++o) adaptive[o].push_back(j[o]);
    for (const auto& j : f.journeys)
      for (int o = 0; o < 3; ++o) fixed[o].push_back(j[o]);
    double first = -1;
    int swaps = 0;
    for (const auto& e : a.log)
      if (e.what == "swap") {
        ++swaps;
        if (first < 0) first = e.t;
      }
    served.push_back(first);
    std::printf("driver %llu: first table served after %.1f h, %d swap(s)\n", static_cast<unsigned long long>(seed),
                first / 3600, swaps);
    EXPECT_GT(first, 0) << "driver " << seed << " not served within 100 h";
  }
  const char* names[] = {"nuisance", "progress", "risk"};
  for (int o = 0; o < 3; ++o) {
    const Stat sa = stat(adaptive[o]), sf = stat(fixed[o]);
    std::printf("%s per journey: adaptive %.2f (sd %.2f, n %ld) vs fixed %.2f (sd %.2f, n %ld)\n", names[o], sa.mean,
                sa.sd, sa.n, sf.mean, sf.sd, sf.n);
  }
  const Stat ra = stat(adaptive[2]), rf = stat(fixed[2]);
  const double t = (rf.mean - ra.mean) / std::sqrt(ra.sd * ra.sd / ra.n + rf.sd * rf.sd / rf.n);
  std::printf("risk: Welch t = %.2f\n", t);
  EXPECT_GT(t, 4);
}

// The background path of the Adapter: the search runs on its own thread while time goes on;
// poll() hands the table over once it is done.
TEST(Adaptation, BackgroundAdapterServesTheTable) {
  AdapterConfig c;
  c.synchronous = false;
  Adapter ad(shipped(), default_table(), c);
  LoopSimulator sim(drifting(), 7);
  std::optional<ControllerTable> got;
  bool started = false;
  while (!got && sim.now() < 100 * 3600) {
    sim.run(default_table(), 60, [&](double t, int l, int k) { ad.observe(t, l, k); });
    got = ad.poll(sim.now());
    if (ad.busy()) {
      started = true;
      for (int i = 0; i < 6000 && ad.busy() && !got; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        got = ad.poll(sim.now());
      }
    }
  }
  EXPECT_TRUE(started);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->version, default_table().version + 1);
  ASSERT_GE(ad.log().size(), 3u);
  EXPECT_EQ(ad.log().back().what, "swap");
  ad.swapped(*got);
  EXPECT_EQ(ad.running().id, got->id);
  // The same evidence does not trigger again: the reference is now the estimate it used.
  EXPECT_EQ(ad.reference().id, got->spec_id);
}
