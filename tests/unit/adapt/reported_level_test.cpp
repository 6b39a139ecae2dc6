// Adaptation fed with the REPORTED level (docs/adaptation.md, "Reported levels"): the
// in-process loop (validate library: the same monitor, analyse, plan and execute libraries as
// the processes) runs journeys with a real analyser, and its classifications and commands
// feed InputTracker -> Adapter exactly as safescad-adapt feeds them from the topics, with the
// shipped adapt.toml. A driver who matches the shipped instance must trigger nothing; the
// drifting driver of adaptation_test.cpp must still be detected. The debouncer's merging is
// checked on hand-made report sequences.
//
// SAFESCAD_ADAPT_MEASURE=1 runs the measurement the docs' table comes from (slow: minutes).
#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "safescad/adapt/process.hpp"
#include "safescad/validate/loop.hpp"

using namespace safescad;
using namespace safescad::adapt;
using namespace safescad::validation;

namespace {
const synth::Spec& spec() {
  static const synth::Spec s = synth::load_spec_file(synth::default_spec_path());
  return s;
}
AdaptProcessConfig shipped_config() {
  return load_adapt_config(std::string(SAFESCAD_SOURCE_DIR) + "/deploy/config/adapt.toml");
}

// The drifting driver of adaptation_test.cpp: 3x faster into I (A->I, S->I), half the
// recovery (I->A, I->S), at every combination.
monitor::DriverRates drifting_rates() {
  monitor::DriverRates r = monitor::DriverRates::defaults();
  for (uint32_t a = 0; a < 4; ++a)
    for (int v = 0; v < r.speeds(); ++v) {
      r.set(a, v, 0, 2, 3 * r.rate(a, v, 0, 2));
      r.set(a, v, 1, 2, 3 * r.rate(a, v, 1, 2));
      r.set(a, v, 2, 0, 0.5 * r.rate(a, v, 2, 0));
      r.set(a, v, 2, 1, 0.5 * r.rate(a, v, 2, 1));
    }
  return r;
}

struct DriverRun {
  double hours = 0;
  double first_deviation_h = -1;  ///< observed... journey hours driven when first flagged
  std::string first_cells;        ///< the deviating cells of the first deviation
  int deviations = 0, swaps = 0;
  std::vector<std::string> log;
  EstimatorCounts counts;
  uint64_t merged = 0, cancelled = 0, dropped = 0, mrms = 0;
  std::vector<RateEstimate> estimates;
  std::vector<RateEstimate> true_path;  ///< the same journeys' TRUE level through the same tracker (oracle path)
};

// One car: journeys of 4 h (seeds seed, seed + 1, ...) until `hours`, one Adapter across
// them (the state file's continuity), fed from the loop's hooks through InputTracker, polled
// every 60 s of journey time with the input's time (as main.cpp). A table the adapter hands
// back is offered to the planner and adopted (as a plan carrying it would). stop_at_deviation:
// stop at the first deviation (no re-synthesis needed to know when).
DriverRun drive(const std::string& analyser, const monitor::DriverRates& rates, double hours, uint64_t seed,
                double settle_s, bool stop_at_deviation) {
  AdaptProcessConfig cfg = shipped_config();
  cfg.adapter.synchronous = true;
  Adapter ad(spec(), default_table(), cfg.adapter);
  InputTracker in(ad, spec().dims, settle_s);
  // The same journeys' true level (the simulator's, at each classification) through the
  // oracle path, for comparing the reported estimate with what the driver did.
  AdapterConfig quiet = cfg.adapter;
  Adapter truth(spec(), default_table(), quiet);
  InputTracker tin(truth, spec().dims, settle_s);
  DriverRun r;
  const double T = 14400;
  ControllerTable running = default_table();
  size_t logged = 0;
  for (int j = 0; r.hours < hours - 1e-9; ++j) {
    LoopSetup s = load_loop_setup("", analyser, running, T, 1);
    s.sim.rates = rates;
    InProcessLoop loop(s, seed + static_cast<uint64_t>(j));
    const double offset = r.hours * 3600;  // journey clocks restart at 0; the car's does not
    loop.on_classification = [&](double t, Level l) {
      // As main.cpp: the oracle's Attentiveness has from_ground_truth set.
      in.on_level(offset + t, l == Level::Unknown ? -1 : static_cast<int>(l), analyser == "oracle");
      tin.on_level(offset + t, static_cast<int>(loop.source().level()), true);
    };
    loop.on_command = [&](double t, const monitor::Command& c) {
      in.on_command(offset + t, c.alerts, c.speed_level, c.mrm);
      tin.on_command(offset + t, c.alerts, c.speed_level, c.mrm);
    };
    bool stop = false;
    for (double t = 60; !stop; t += 60) {
      const bool more = loop.run_until(t);
      if (auto table = ad.poll(in.fed_until())) {
        if (loop.offer_table(*table)) ++r.swaps;
        ad.swapped(*table);
        running = *table;
      }
      for (; logged < ad.log().size(); ++logged) {
        const LogEntry& e = ad.log()[logged];
        r.log.push_back("[" + std::to_string(e.t / 3600).substr(0, 6) + " h] " + e.what + ": " +
                        e.reason.substr(0, 400));
        if (e.what != "deviation") continue;
        ++r.deviations;
        if (r.first_deviation_h < 0) {
          r.first_deviation_h = e.t / 3600;
          r.first_cells = e.reason;
        }
        if (stop_at_deviation) stop = true;
      }
      if (!more) break;
    }
    const JourneyResult jr = loop.finish();
    r.mrms += jr.mrms;
    in.on_silence();  // the car stops: no change across journeys
    tin.on_silence();
    r.hours += T / 3600;
    if (stop) break;
  }
  r.counts = ad.estimator().counts();
  r.estimates = ad.estimator().estimates(true);
  r.true_path = truth.estimator().estimates(false);
  r.merged = in.debouncer().merged();
  r.cancelled = in.debouncer().cancelled();
  r.dropped = in.debouncer().dropped();
  return r;
}

// Runs `cars` cars on 2 threads.
std::vector<DriverRun> drive_cars(const std::string& analyser, const monitor::DriverRates& rates, double hours,
                                  uint64_t first_seed, int cars, double settle_s, bool stop_at_deviation) {
  std::vector<DriverRun> out(static_cast<size_t>(cars));
  std::vector<std::thread> th;
  for (int w = 0; w < 2; ++w)
    th.emplace_back([&, w] {
      for (int c = w; c < cars; c += 2)
        out[static_cast<size_t>(c)] =
            drive(analyser, rates, hours, first_seed + 1000 * static_cast<uint64_t>(c), settle_s, stop_at_deviation);
    });
  for (auto& t : th) t.join();
  return out;
}

const char* kLevel = "ASI";
std::string alerts_of(uint32_t a) { return std::string(1, (a & 2) ? '1' : '0') + ((a & 1) ? '1' : '0'); }

// Per transition (pooled over alert sets): observed n / exposure against the true rate x
// exposure (the expected n), over all cars.
void print_estimates(const std::vector<DriverRun>& runs, const monitor::DriverRates& truth) {
  std::map<std::string, std::array<double, 5>> by;  // key -> n, expected, exposure, true-path n, exposure
  for (const auto& r : runs)
    for (const auto& e : r.true_path) {
      const std::string k = std::string(1, kLevel[e.from]) + "->" + kLevel[e.to] + " " + alerts_of(e.alerts);
      by[k][3] += static_cast<double>(e.n);
      by[k][4] += e.exposure;
    }
  for (const auto& r : runs)
    for (const auto& e : r.estimates) {
      const std::string k = std::string(1, kLevel[e.from]) + "->" + kLevel[e.to] + " " + alerts_of(e.alerts);
      auto& x = by[k];
      x[0] += static_cast<double>(e.n);
      x[1] += truth.rate(e.alerts, 0, e.from, e.to) * e.exposure;
      x[2] += e.exposure;
    }
  for (const auto& [k, x] : by)
    if (x[1] >= 1 || x[0] >= 1 || x[3] >= 1)
      std::printf(
          "  %s: reported n %.0f in %.0f s (rate %.3g/s), true rate x exposure %.1f: observed/true %.2f; "
          "true path n %.0f in %.0f s (rate %.3g/s)\n",
          k.c_str(), x[0], x[2], x[0] / std::max(x[2], 1.0), x[1], x[0] / std::max(x[1], 1e-9), x[3], x[4],
          x[3] / std::max(x[4], 1.0));
}

void summarise(const char* what, const std::vector<DriverRun>& runs, const monitor::DriverRates& truth) {
  double h = 0;
  int dev = 0, swaps = 0;
  uint64_t merged = 0, cancelled = 0, dropped = 0, mrms = 0;
  for (const auto& r : runs) {
    h += r.hours;
    dev += r.deviations;
    swaps += r.swaps;
    merged += r.merged;
    cancelled += r.cancelled;
    dropped += r.dropped;
    mrms += r.mrms;
  }
  std::printf(
      "%s: %zu cars, %.0f h: %d deviation(s) (%.2f per 100 h), %d swap(s); debouncer merged %llu, cancelled %llu, "
      "dropped %llu; %llu MRMs\n",
      what, runs.size(), h, dev, 100.0 * dev / h, swaps, static_cast<unsigned long long>(merged),
      static_cast<unsigned long long>(cancelled), static_cast<unsigned long long>(dropped),
      static_cast<unsigned long long>(mrms));
  for (size_t i = 0; i < runs.size(); ++i)
    if (runs[i].first_deviation_h >= 0)
      std::printf("  car %zu: first deviation after %.2f h: %s\n", i, runs[i].first_deviation_h,
                  runs[i].first_cells.substr(0, 600).c_str());
  print_estimates(runs, truth);
  std::fflush(stdout);
}

bool measuring() { return std::getenv("SAFESCAD_ADAPT_MEASURE") != nullptr; }
}  // namespace

// The measurement behind docs/adaptation.md's table (run by hand: minutes of CPU).
TEST(ReportedLevelMeasure, MatchingAndDriftingDriversWithRealAnalysers) {
  if (!measuring()) GTEST_SKIP() << "set SAFESCAD_ADAPT_MEASURE=1 to run the measurement";
  const double hours = std::atof(std::getenv("SAFESCAD_ADAPT_MEASURE"));
  const double h = hours > 0 ? hours : 100;
  const char* an = std::getenv("SAFESCAD_ADAPT_ANALYSER");
  const std::string analyser = an ? an : "rules";
  const char* st = std::getenv("SAFESCAD_ADAPT_SETTLE");
  const double settle = st ? std::atof(st) : shipped_config().report_settle_s;
  const char* cs = std::getenv("SAFESCAD_ADAPT_CARS");
  const int cars = cs ? std::atoi(cs) : 4;
  const bool drift = std::getenv("SAFESCAD_ADAPT_DRIFT") != nullptr;
  const monitor::DriverRates truth = drift ? drifting_rates() : monitor::DriverRates::defaults();
  const auto runs = drive_cars(analyser, truth, h, 1, cars, settle, drift);
  const std::string what = analyser + (drift ? " drifting" : " matching") + " settle " + std::to_string(settle);
  summarise(what.c_str(), runs, truth);
  for (const auto& r : runs)
    for (const auto& l : r.log) std::printf("    %s\n", l.c_str());
}

// ---- the loop with the rules analyser, as safescad-adapt sees it ---------------------------

namespace {
// Pooled over the cars, the reported rate of from -> to under alerts 00 over the true one.
double observed_over_true(const std::vector<DriverRun>& runs, const monitor::DriverRates& truth, int from, int to) {
  double n = 0, expected = 0;
  for (const auto& r : runs)
    for (const auto& e : r.estimates)
      if (e.from == from && e.to == to && e.alerts == 0) {
        n += static_cast<double>(e.n);
        expected += truth.rate(0, 0, from, to) * e.exposure;
      }
  return n / expected;
}

// `cars` matching cars x `hours` with `analyser` and the shipped settings: no deviation, no
// swap, and the reported alert-free transitions within [1/1.3, 1.3] of the true rates.
std::vector<DriverRun> expect_matching_untriggered(const std::string& analyser, int cars, double hours) {
  const auto cfg = shipped_config();
  EXPECT_GT(cfg.report_settle_s, 0);
  const monitor::DriverRates truth = monitor::DriverRates::defaults();
  const auto runs = drive_cars(analyser, truth, hours, 1, cars, cfg.report_settle_s, false);
  summarise((analyser + " matching, shipped settle").c_str(), runs, truth);
  for (size_t i = 0; i < runs.size(); ++i) {
    EXPECT_EQ(runs[i].deviations, 0) << analyser << " car " << i << ": " << runs[i].first_cells;
    EXPECT_EQ(runs[i].swaps, 0) << analyser << " car " << i;
    EXPECT_GT(runs[i].merged, 0u) << analyser << " car " << i << ": two-level changes are published through S";
  }
  for (auto [from, to] : {std::pair{0, 1}, {0, 2}, {1, 0}, {1, 2}}) {
    const double q = observed_over_true(runs, truth, from, to);
    EXPECT_GT(q, 1 / 1.3) << analyser << " " << kLevel[from] << "->" << kLevel[to];
    EXPECT_LT(q, 1.3) << analyser << " " << kLevel[from] << "->" << kLevel[to];
  }
  return runs;
}

// 16 drifting cars with `analyser` and the shipped settings: every car flagged within 48 h
// of driving and all but one within 24 h (median at most 16 h), on a transition the driver
// really changed (into I, or out of it).
void expect_drifting_detected(const std::string& analyser) {
  const auto cfg = shipped_config();
  const monitor::DriverRates truth = drifting_rates();
  const auto runs = drive_cars(analyser, truth, 48, 1, 16, cfg.report_settle_s, true);
  summarise((analyser + " drifting, shipped settle").c_str(), runs, truth);
  std::vector<double> hours;
  for (size_t i = 0; i < runs.size(); ++i) {
    ASSERT_GE(runs[i].first_deviation_h, 0) << analyser << " car " << i << " not detected in 48 h";
    hours.push_back(runs[i].first_deviation_h);
    const std::string& c = runs[i].first_cells;
    const std::string first = c.substr(c.find(':') + 2, 4);  // "X->Y" of the largest deviation
    EXPECT_TRUE(first == "A->I" || first == "S->I" || first == "I->A" || first == "I->S")
        << analyser << " car " << i << ": " << c;
  }
  std::sort(hours.begin(), hours.end());
  EXPECT_LE(hours[hours.size() - 2], 24.0) << analyser << ": more than one car needed over 24 h";
  EXPECT_LE(hours[hours.size() / 2], 16.0) << analyser << ": median time to detection";
  std::printf("%s: time to detection (h), 16 cars: median %.2f, second largest %.2f, largest %.2f\n", analyser.c_str(),
              hours[hours.size() / 2], hours[hours.size() - 2], hours.back());
}
}  // namespace

// A driver with exactly the shipped rates, the rules analyser, the shipped loop (tau 15 s,
// MRMs interrupt observation) and the shipped adapt.toml: 4 cars x 80 h, the deviation test
// every minute. Without the debouncer every such car is flagged within ~12 h (A->I never
// reported: each one is published A -> S -> I; checked below on one car), and swapped to a
// table it does not need. With it: no deviation. False alarms: the test is the shipped one
// (99 % intervals outside [r/1.5, 1.5 r]); with the residual bias of the reported path
// (observed/true 0.8-1.05 on the alert-free transitions, asserted inside [1/1.3, 1.3], docs/
// adaptation.md) a matching car's intervals stay inside the margin band, so a flag here is a
// real regression, not chance (0 in the 800 h measured for the docs).
TEST(ReportedLevel, MatchingDriverWithTheRulesAnalyserTriggersNothing) {
  const monitor::DriverRates truth = monitor::DriverRates::defaults();
  expect_matching_untriggered("rules", 4, 80);
  // The control: the same car without the debouncer is flagged, on A->I seen too rarely.
  const DriverRun raw = drive("rules", truth, 24, 1, 0, true);
  ASSERT_GE(raw.first_deviation_h, 0) << "the reported path without the debouncer was expected to look deviating";
  EXPECT_NE(raw.first_cells.find("A->I"), std::string::npos) << raw.first_cells;
}

// The drifting driver of adaptation_test.cpp with the rules analyser and the shipped
// settings, 16 cars: every car is flagged within 48 h of driving and all but one within 24 h
// (median at most 16 h), on a transition the driver really changed (into I, or out of it).
// The time to detection has a tail: over 16 cars it was 8.2-16.5 h for 14, 21.4 h and 26.6 h
// for the others (without the planner's start-up grace, whose first seconds change each
// journey's random path: 8.7-19.9 h and one at 35.2 h). Four cars, as this test had, passed
// or failed by their seeds' luck against a 24 h bound; the distribution is what is asserted.
TEST(ReportedLevel, DriftingDriverWithTheRulesAnalyserIsStillDetected) { expect_drifting_detected("rules"); }

// The same two checks with the shipped dnn (takeover-v3, per-driver baseline), as
// safescad-adapt would see its reports. takeover-v2 gave 8.75 needless deviations per 100 h
// here (docs/adaptation.md); takeover-v3 gave none in 1216 h (8 cars x 152 h) and flagged 16
// drifting cars after 8.6-25.5 h (median 11.4 h).
TEST(ReportedLevel, MatchingDriverWithTheDnnAnalyserTriggersNothing) { expect_matching_untriggered("dnn", 4, 80); }

TEST(ReportedLevel, DriftingDriverWithTheDnnAnalyserIsStillDetected) { expect_drifting_detected("dnn"); }

// ---- the debouncer on hand-made report sequences ------------------------------------------

namespace {
struct Fed {
  AdapterConfig ac;
  Adapter a{spec(), default_table(), ac};
  InputTracker in;
  explicit Fed(double settle) : in(a, spec().dims, settle) {}
  const RateEstimator& e() const { return a.estimator(); }
  long n(int from, int to, uint32_t alerts = 0) const { return e().estimate(from, to, alerts, 0).n; }
  double exposure(int level, uint32_t alerts = 0) const {
    return e().estimate(level, level == 0 ? 1 : 0, alerts, 0).exposure;
  }
};
}  // namespace

TEST(ReportDebouncer, TwoLevelChangeThroughTheIntermediateLevelIsOneTransition) {
  Fed f(4);
  f.in.on_level(0, 0);
  f.in.on_level(100, 1);                   // A -> S reported ...
  EXPECT_DOUBLE_EQ(f.in.fed_until(), 96);  // the adapter is fed settle_s behind the input ...
  f.in.on_level(101.5, 2);                 // ... S -> I 1.5 s later: the intermediate S of A -> I
  f.in.on_level(105, 2);                   // I has held 3.5 s: not yet settled
  EXPECT_TRUE(f.in.debouncer().pending());
  EXPECT_DOUBLE_EQ(f.in.fed_until(), 100);  // ... and no further than an unsettled chain's start
  EXPECT_EQ(f.e().observed_changes(), 0);
  f.in.on_level(105.5, 2);  // held 4 s: settled
  EXPECT_FALSE(f.in.debouncer().pending());
  EXPECT_EQ(f.n(0, 2), 1);
  EXPECT_EQ(f.n(0, 1), 0);
  EXPECT_EQ(f.n(1, 2), 0);
  EXPECT_EQ(f.e().observed_changes(), 1);
  f.in.on_level(200, 0);                 // I -> A held to the end of the journey
  f.in.on_silence();                     // at 200: observation ends at 196, the unsettled chain from 200 is dropped
  EXPECT_DOUBLE_EQ(f.exposure(0), 100);  // A 0..100
  EXPECT_DOUBLE_EQ(f.exposure(2), 96);   // I from the chain's first report (100) to 196; the S never counts
  EXPECT_DOUBLE_EQ(f.exposure(1), 0);
  EXPECT_EQ(f.in.debouncer().merged(), 1u);
  EXPECT_EQ(f.in.debouncer().dropped(), 1u);
  EXPECT_EQ(f.e().observed_changes(), 1);
}

TEST(ReportDebouncer, FlickerBackToTheSettledLevelIsNoTransition) {
  Fed f(4);
  f.in.on_level(0, 0);
  f.in.on_level(50, 1);  // A -> S -> A -> S -> A, each within 4 s of the previous change
  f.in.on_level(51, 0);
  f.in.on_level(53, 1);
  f.in.on_level(56, 0);
  f.in.on_level(59.9, 0);  // 3.9 s after the last change: still pending
  EXPECT_TRUE(f.in.debouncer().pending());
  f.in.on_level(60, 0);
  EXPECT_FALSE(f.in.debouncer().pending());
  EXPECT_EQ(f.e().observed_changes(), 0);
  EXPECT_EQ(f.in.debouncer().cancelled(), 1u);
  f.in.on_level(100, 1);  // a real A -> S: held, so counted at 100
  f.in.on_level(110, 1);
  EXPECT_EQ(f.n(0, 1), 1);
  f.in.on_silence();
  EXPECT_DOUBLE_EQ(f.exposure(0), 100);  // the flicker's 10 s are A
  EXPECT_DOUBLE_EQ(f.exposure(1), 6);    // 100 .. 106: observation ends settle_s before the interruption
}

TEST(ReportDebouncer, SettledLevelsAreSeparateTransitions) {
  Fed f(4);
  f.in.on_level(0, 0);
  f.in.on_level(10, 1);  // S held 4 s exactly: settled, then S -> I is its own transition
  f.in.on_level(14, 2);
  f.in.on_level(20, 2);
  EXPECT_EQ(f.n(0, 1), 1);
  EXPECT_EQ(f.n(1, 2), 1);
  EXPECT_EQ(f.n(0, 2), 0);
}

TEST(ReportDebouncer, TransitionCountsUnderTheCombinationBeforeTheChainAndCommandsSplitItsExposure) {
  Fed f(4);
  f.in.on_level(0, 0);
  f.in.on_level(10, 1);                   // A -> S under 00 ...
  f.in.on_command(10.1, 0b10, 0, false);  // the planner reacts to the intermediate S: acoustic
  f.in.on_level(11.5, 2);                 // ... -> I
  f.in.on_command(11.6, 0b01, 0, false);  // haptic
  f.in.on_level(20, 2);                   // settled
  EXPECT_EQ(f.n(0, 2, 0b00), 1);
  EXPECT_EQ(f.e().observed_changes(), 1);
  f.in.on_silence();
  EXPECT_NEAR(f.exposure(2, 0b00), 0.1, 1e-12);  // 10 .. 10.1: I (the chain's level) under 00
  EXPECT_NEAR(f.exposure(2, 0b10), 1.5, 1e-12);  // 10.1 .. 11.6, I under acoustic
  EXPECT_NEAR(f.exposure(2, 0b01), 4.4, 1e-12);  // 11.6 .. 16 (interrupted at 20, settle 4 s)
  EXPECT_NEAR(f.exposure(2, 0b00) + f.exposure(2, 0b10) + f.exposure(2, 0b01), 6, 1e-12);
}

// An interruption ends observation where the report is settled: settle_s before it (an MRM
// starts on the late report of a long I; an exit in its last seconds was not reported yet),
// or at an unsettled chain's first change, whichever is earlier.
TEST(ReportDebouncer, InterruptionEndsObservationWhereTheReportIsSettled) {
  Fed f(4);
  f.in.on_level(0, 0);
  f.in.on_level(30, 1);
  f.in.on_level(31, -1);  // unknown 1 s later: which change the driver made is unknown
  EXPECT_EQ(f.e().observed_changes(), 0);
  EXPECT_DOUBLE_EQ(f.e().observed_seconds(), 27);  // 0 .. 31 - 4
  EXPECT_EQ(f.in.debouncer().dropped(), 1u);
  f.in.on_level(40, 2);  // afresh in I
  f.in.on_level(50, 2);
  f.in.on_command(55, 0, 0, true);  // an MRM interrupts; no chain pending: I 40 .. 51
  EXPECT_DOUBLE_EQ(f.e().observed_seconds(), 38);
  EXPECT_DOUBLE_EQ(f.exposure(2), 11);
}

TEST(ReportDebouncer, ZeroSettleTimePassesEverythingThrough) {
  Fed f(0);
  f.in.on_level(0, 0);
  f.in.on_level(10, 1);
  f.in.on_level(10.5, 2);
  f.in.on_level(11, 0);
  EXPECT_EQ(f.e().observed_changes(), 3);
  EXPECT_DOUBLE_EQ(f.in.fed_until(), 11);
  EXPECT_THROW(ReportDebouncer(f.a, -1), std::invalid_argument);
  EXPECT_THROW(ReportDebouncer(f.a, std::nan("")), std::invalid_argument);
}

TEST(ReportDebouncer, GroundTruthLevelsAreNotDebounced) {
  Fed f(4);
  f.in.on_level(0, 0, true);
  f.in.on_level(10, 1, true);  // the oracle's A -> S -> I within 1 s is what the driver did
  f.in.on_level(11, 2, true);
  f.in.on_level(11.5, 1, true);
  EXPECT_FALSE(f.in.debouncer().pending());
  EXPECT_EQ(f.n(0, 1), 1);
  EXPECT_EQ(f.n(1, 2), 1);
  EXPECT_EQ(f.n(2, 1), 1);
  EXPECT_DOUBLE_EQ(f.in.fed_until(), 11.5);
  f.in.on_level(20, 0);  // an analysed report is debounced; a ground-truth one resolves it first
  f.in.on_level(21, 2, true);
  EXPECT_EQ(f.n(1, 0), 1);
  EXPECT_EQ(f.n(0, 2), 1);
}
