// The dnn analyser serves every driver (issue 17, docs/dnn.md "Serving every driver"): on a
// CI-sized sample of 4 h journeys with distinct drivers, in the loop as shipped (default
// controller, tau 15 s with its minimum-risk manoeuvres), the per-driver baseline model
// takeover-v3 meets the tail goals: no journey more than 10 % of its classifications two
// levels off, the 95th percentile journey's nuisance at most 3 x the median's, pooled
// accuracy at least 95 %. The sample must hold drivers the uncalibrated takeover-v2 misread
// (arousal trait |a| >= 1: 40 % accuracy on the diagnosis seeds), or the test proves nothing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "safescad/analyse/dnn.hpp"
#include "safescad/controller_table.hpp"
#include "safescad/monitor/source.hpp"
#include "safescad/validate/loop.hpp"
#include "safescad/validate/tail.hpp"

using namespace safescad;
using namespace safescad::validation;

namespace {
constexpr double kJourneyS = 14400;  // the goal is stated for 4 h journeys
constexpr int kJourneys = 40;
constexpr uint64_t kFirstSeed = 31001;  // not a seed the model or the baseline was tuned on (docs/dnn.md)
}  // namespace

TEST(DnnTail, BaselineModelServesEveryDriverOnACiSample) {
  LoopSetup s = load_loop_setup("", "dnn", default_table(), kJourneyS, 100);
  ASSERT_EQ(s.execute.takeover_window_s, 15.0) << "the shipped execute.toml default";
  analyse::dnn::DnnSettings ds;
  ds.model = "models/takeover-v3.model.json";
  ds.regions = "models/takeover-v3.regions.json";
  {
    const analyse::dnn::DnnAnalyser probe(ds);
    ASSERT_TRUE(probe.model().baseline.enabled) << "takeover-v3 carries the per-driver baseline";
  }
  s.make_analyser = [ds] { return std::make_unique<analyse::dnn::DnnAnalyser>(ds); };
  // The sample's drivers: how many have the traits the uncalibrated model misreads.
  int far = 0;
  for (int i = 0; i < kJourneys; ++i) {
    monitor::SimParams p = s.sim;
    p.seed = kFirstSeed + static_cast<uint64_t>(i);
    const monitor::DriverTraits t = monitor::SimSource::driver_traits(p);
    const double a =
        0.5 * t.heart_rate_bpm / p.signals.driver_hr_sd_bpm + 0.5 * t.skin_conductance_us / p.signals.driver_sc_sd_us;
    far += std::fabs(a) >= 1.0;
  }
  EXPECT_GE(far, 3) << "the sample must hold drivers far from the label model's optimum";

  const std::vector<JourneyResult> js = run_journeys(s, kJourneys, kFirstSeed, 2);
  const TailMetrics m = tail_metrics(js);
  std::printf("%d journeys of %g s (seeds %llu..), %d drivers with |arousal| >= 1\n%s", kJourneys, kJourneyS,
              static_cast<unsigned long long>(kFirstSeed), far, m.line().c_str());
  for (size_t i = 0; i < js.size(); ++i)
    EXPECT_LE(m.two_off[i], 0.10) << "journey seed " << js[i].seed << " is " << 100 * m.two_off[i]
                                  << " % two levels off";
  EXPECT_LE(m.tail_ratio, 3.0) << "nuisance p95 " << m.nuisance_p95 << " vs median " << m.nuisance_median;
  EXPECT_GE(m.accuracy, 0.95);
}
