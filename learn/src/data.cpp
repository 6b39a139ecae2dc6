#include "safescad/learn/data.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <sstream>

#include "safescad/monitor/driver_model.hpp"
#include "safescad/monitor/sample.hpp"
#include "safescad/monitor/vehicle.hpp"
#include "safescad/result.hpp"

namespace safescad::learn {

namespace {
constexpr int kF = analyse::kFeatureCount;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

uint64_t stream_seed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9e3779b97f4a7c15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}
}  // namespace

std::string csv_header() {
  std::string h = "driver,t_s,true_level";
  for (int i = 0; i < kF; ++i) {
    h += ',';
    h += analyse::feature_name(static_cast<analyse::Feature>(i));
  }
  return h + ",intention,takeover_time_s,takeover_quality";
}

void write_csv(const std::vector<Row>& rows, const std::string& path) {
  std::ofstream o(path);
  if (!o) throw StartupError("cannot write " + path);
  o << csv_header() << "\n";
  char buf[64];
  for (const Row& r : rows) {
    o << r.driver << ',' << r.t_s << ',';
    if (r.true_level >= 0) o << r.true_level;
    for (double v : r.x) {
      o << ',';
      if (std::isfinite(v)) {
        std::snprintf(buf, sizeof buf, "%.6g", v);
        o << buf;
      }
    }
    std::snprintf(buf, sizeof buf, ",%d,%.4f,%.4f\n", r.intention, r.takeover_time_s, r.takeover_quality);
    o << buf;
  }
  if (!o) throw StartupError("writing " + path + " failed");
}

std::vector<Row> read_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw StartupError("cannot open data file " + path);
  std::string line;
  if (!std::getline(in, line)) throw StartupError(path + ": empty file (expected header)");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line != csv_header()) throw StartupError(path + ": line 1: header must be exactly: " + csv_header());
  const std::vector<std::string> names = split(csv_header());
  std::vector<Row> rows;
  size_t ln = 1;
  while (std::getline(in, line)) {
    ++ln;
    if (line.empty() || line == "\r") continue;
    const auto cells = split(line);
    if (cells.size() != names.size())
      throw StartupError(path + ": line " + std::to_string(ln) + ": " + std::to_string(cells.size()) +
                         " cells, expected " + std::to_string(names.size()));
    auto num = [&](size_t c, bool allow_empty) -> double {
      if (cells[c].empty()) {
        if (allow_empty) return kNaN;
        throw StartupError(path + ": line " + std::to_string(ln) + ": column " + names[c] + ": empty");
      }
      double v = 0;
      const char* b = cells[c].data();
      auto [p, ec] = std::from_chars(b, b + cells[c].size(), v);
      if (ec != std::errc() || p != b + cells[c].size() || !std::isfinite(v))
        throw StartupError(path + ": line " + std::to_string(ln) + ": column " + names[c] + ": bad number '" +
                           cells[c] + "'");
      return v;
    };
    Row r;
    r.driver = static_cast<int>(num(0, false));
    r.t_s = num(1, false);
    const double tl = num(2, true);
    r.true_level = std::isnan(tl) ? -1 : static_cast<int>(tl);
    if (r.true_level < -1 || r.true_level > 2)
      throw StartupError(path + ": line " + std::to_string(ln) + ": column true_level: '" + cells[2] +
                         "' is not 0, 1 or 2");
    for (int i = 0; i < kF; ++i) r.x[static_cast<size_t>(i)] = num(static_cast<size_t>(3 + i), true);
    const double it = num(3 + kF, false);
    if (it != 0.0 && it != 1.0)
      throw StartupError(path + ": line " + std::to_string(ln) + ": column intention: '" + cells[3 + kF] +
                         "' is not 0 or 1");
    r.intention = static_cast<int>(it);
    r.takeover_time_s = num(4 + kF, false);
    r.takeover_quality = num(5 + kF, false);
    if (r.takeover_time_s < 0)
      throw StartupError(path + ": line " + std::to_string(ln) + ": column takeover_time_s: negative");
    rows.push_back(r);
  }
  return rows;
}

std::vector<Row> generate(const GeneratorSettings& s) {
  const TakeoverParams& tp = s.takeover;
  std::vector<Row> rows;
  monitor::SignalParams sp;
  sp.eye_dropout *= s.dropout_scale;
  sp.cardiac_dropout *= s.dropout_scale;
  sp.eda_dropout *= s.dropout_scale;
  sp.vehicle_dropout *= s.dropout_scale;
  const double dt = 1.0 / s.rate_hz;
  const int stride = std::max(1, static_cast<int>(std::lround(s.stride_s * s.rate_hz)));
  const int64_t window_ns = static_cast<int64_t>(s.window.length_s * 1e9);
  for (int d = 0; d < s.drivers; ++d) {
    monitor::SignalModel sig(sp, stream_seed(s.seed, 3 * static_cast<uint64_t>(d)));
    std::mt19937_64 rng(stream_seed(s.seed, 3 * static_cast<uint64_t>(d) + 1));
    std::normal_distribution<double> N(0.0, 1.0);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    const monitor::DriverTraits& tr = sig.traits();
    const double zp = tr.pupil_mm / sp.driver_pupil_sd_mm;
    const double zh = tr.heart_rate_bpm / sp.driver_hr_sd_bpm, zs = tr.skin_conductance_us / sp.driver_sc_sd_us;
    monitor::VehicleParams vp;
    vp.initial_speed_kmh = 30.0 + 30.0 * U(rng);
    monitor::VehicleModel car(vp);
    analyse::FeatureWindow win(s.window);
    const int steps = static_cast<int>(s.seconds_per_driver * s.rate_hz);
    double seg_end = 0;
    int level = 0;
    for (int k = 0; k < steps; ++k) {
      const double t = k * dt;
      if (t >= seg_end) {
        const double u = U(rng);
        level = u < s.level_share[0] ? 0 : (u < s.level_share[0] + s.level_share[1] ? 1 : 2);
        seg_end = t + s.segment_min_s + (s.segment_max_s - s.segment_min_s) * U(rng);
        const double pick = U(rng);
        // stop_share 0 draws exactly as before (same rows for the same seed).
        if (s.stop_share > 0.0 && U(rng) < s.stop_share)
          car.set_setpoint(0.0);
        else
          car.set_setpoint(std::array<double, 4>{30.0, 40.0, 50.0, 60.0}[static_cast<size_t>(pick * 4.0) % 4]);
      }
      if (k > 0) car.advance(dt);
      monitor::Sample smp;
      smp.t_ns = static_cast<int64_t>(std::llround(t * 1e9));
      sig.physiology(static_cast<Level>(level), smp);
      sig.vehicle(car, k == 0 ? 0.0 : dt, smp);
      msg::SensorSample m{};
      monitor::to_message(smp, m);
      m.stamp.sim_ns = smp.t_ns;
      analyse::CleanSample cs = analyse::sanitise(m);
      win.push(cs);
      // A row once the window is full, on the stride; windows straddling a level change
      // are kept (the loop sees them too) and labelled with the current level.
      if (smp.t_ns < window_ns || k % stride != 0) continue;
      const analyse::Features f = win.features();
      Row r;
      r.driver = d;
      r.t_s = t;
      r.true_level = level;
      for (int i = 0; i < kF; ++i)
        r.x[static_cast<size_t>(i)] = f.support[static_cast<size_t>(i)] > 0 ? f.value[static_cast<size_t>(i)] : kNaN;
      const double v = car.speed_kmh();
      // The driver's arousal (heart rate, skin conductance): performance follows an inverted
      // U around the optimum (Yerkes-Dodson), both take-over time and quality; the level
      // (out of the loop) sets the readiness the U is centred on.
      const double trait = 0.5 * zh + 0.5 * zs;
      const double qa = trait - tp.arousal_optimum;
      // Intention: a drowsy driver whose arousal (lowered by the level) is very low does not respond.
      const double zi = trait - tp.arousal_level_drop * level + tp.intention_noise * N(rng);
      // ... and a semi-attentive driver absorbed in a demanding side task (high arousal from
      // the task, not the road) declines too: intention is not monotone in arousal.
      const double engaged = trait + tp.intention_noise * N(rng);
      r.intention = (level == 2 && zi < tp.no_intention_below_i) || (level == 1 && zi < tp.no_intention_below_s) ||
                            (level == 1 && engaged > tp.no_intention_engaged_above_s)
                        ? 0
                        : 1;
      const double time = tp.base_time_s[static_cast<size_t>(level)] + tp.time_pupil_gain_s * (1.0 + level) * (-zp) +
                          tp.time_arousal_curv_s * qa * qa + tp.time_speed_gain_s * (v - 45.0) / 15.0 +
                          tp.time_noise_s * N(rng);
      r.takeover_time_s = std::max(0.5, time);
      r.takeover_quality = std::clamp(tp.quality_peak - tp.quality_level_drop[static_cast<size_t>(level)] -
                                          tp.quality_arousal_curv * qa * qa +
                                          tp.quality_speed_gain * (v - 30.0) / 30.0 + tp.quality_noise * N(rng),
                                      0.0, 1.0);
      rows.push_back(r);
    }
  }
  return rows;
}

analyse::dnn::LabelInfo fit_label_info(const std::vector<Row>& train) {
  if (train.size() < 10)
    throw StartupError("fit_label_info: need at least 10 training rows, got " + std::to_string(train.size()));
  double sum = 0, sq = 0;
  std::vector<double> q;
  for (const Row& r : train)
    sum += r.takeover_time_s, sq += r.takeover_time_s * r.takeover_time_s, q.push_back(r.takeover_quality);
  const double n = static_cast<double>(train.size()), mean = sum / n,
               sd = std::sqrt(std::max(0.0, sq / n - mean * mean));
  std::sort(q.begin(), q.end());
  analyse::dnn::LabelInfo li;
  li.time_lo_s = mean - sd;
  li.time_hi_s = mean + sd;
  li.quality_lo = q[q.size() / 3];
  li.quality_hi = q[2 * q.size() / 3];
  if (!(li.time_lo_s < li.time_hi_s) || !(li.quality_lo < li.quality_hi))
    throw StartupError("fit_label_info: labels have no spread");
  std::array<std::vector<double>, 3> tc, qc;
  for (const Row& r : train) {
    const auto c = classes(r, li);
    tc[static_cast<size_t>(c[1])].push_back(r.takeover_time_s);
    qc[static_cast<size_t>(c[2])].push_back(r.takeover_quality);
  }
  auto median = [](std::vector<double>& v, double fallback) {
    if (v.empty()) return fallback;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  li.time_class_s = {median(tc[0], li.time_lo_s), median(tc[1], mean), median(tc[2], li.time_hi_s)};
  li.quality_class = {median(qc[0], li.quality_lo), median(qc[1], 0.5 * (li.quality_lo + li.quality_hi)),
                      median(qc[2], li.quality_hi)};
  return li;
}

std::array<int, 3> classes(const Row& r, const analyse::dnn::LabelInfo& li) noexcept {
  const int t = r.takeover_time_s < li.time_lo_s ? 0 : (r.takeover_time_s > li.time_hi_s ? 2 : 1);
  const int q = r.takeover_quality < li.quality_lo ? 0 : (r.takeover_quality > li.quality_hi ? 2 : 1);
  return {r.intention, t, q};
}

Split split_by_driver(const std::vector<Row>& rows, double vs, double ts, uint64_t seed) {
  std::map<int, int> part;  // driver -> 0 train, 1 validation, 2 test
  std::vector<int> drivers;
  for (const Row& r : rows)
    if (part.emplace(r.driver, 0).second) drivers.push_back(r.driver);
  std::mt19937_64 rng(seed);
  std::shuffle(drivers.begin(), drivers.end(), rng);
  const size_t nv = static_cast<size_t>(std::lround(vs * static_cast<double>(drivers.size())));
  const size_t nt = static_cast<size_t>(std::lround(ts * static_cast<double>(drivers.size())));
  for (size_t i = 0; i < drivers.size(); ++i) part[drivers[i]] = i < nv ? 1 : (i < nv + nt ? 2 : 0);
  Split s;
  for (const Row& r : rows) (part[r.driver] == 0 ? s.train : part[r.driver] == 1 ? s.validation : s.test).push_back(r);
  return s;
}

}  // namespace safescad::learn
