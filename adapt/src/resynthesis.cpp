#include "safescad/adapt/resynthesis.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>

#include "safescad/synth/export.hpp"

namespace safescad::adapt {
namespace {
std::string num(double x) {
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}
std::string triple(const std::array<double, 3>& v) {
  return "nuisance " + num(v[0]) + ", progress " + num(v[1]) + " km, risk " + num(v[2]);
}
struct Cancelled {};
}  // namespace

void validate(const ResynthConfig& c) {
  if (c.population < 2 || c.population > 100000)
    throw ConfigError("population must be in 2..100000, got " + std::to_string(c.population));
  if (c.generations < 1 || c.generations > 100000)
    throw ConfigError("generations must be in 1..100000, got " + std::to_string(c.generations));
  if (c.local_steps < 0 || c.local_steps > 1000)
    throw ConfigError("local_steps must be in 0..1000, got " + std::to_string(c.local_steps));
  if (c.threads < 1 || c.threads > 64) throw ConfigError("threads must be in 1..64, got " + std::to_string(c.threads));
  if (!std::isfinite(c.min_risk_improvement) || c.min_risk_improvement < 0 || c.min_risk_improvement >= 1)
    throw ConfigError("min_risk_improvement must be in [0, 1), got " + num(c.min_risk_improvement));
  if (!std::isfinite(c.max_nuisance_increase) || c.max_nuisance_increase < 0)
    throw ConfigError("max_nuisance_increase must be finite and >= 0, got " + num(c.max_nuisance_increase));
  if (!std::isfinite(c.max_progress_loss) || c.max_progress_loss < 0 || c.max_progress_loss >= 1)
    throw ConfigError("max_progress_loss must be in [0, 1), got " + num(c.max_progress_loss));
  if (!std::isfinite(c.tolerance) || c.tolerance < 0 || c.tolerance > 1e-3)
    throw ConfigError("tolerance must be in [0, 1e-3], got " + num(c.tolerance));
  for (auto [key, v] : {std::pair{"max_nuisance", c.choice.max_nuisance},
                        std::pair{"min_progress", c.choice.min_progress}, std::pair{"max_risk", c.choice.max_risk}})
    if (std::isinf(v)) throw ConfigError(std::string(key) + " must be finite or unset (NaN), got " + num(v));
}

Outcome resynthesise(const synth::Spec& estimated, const ControllerTable& running, const ResynthConfig& c,
                     const std::atomic<bool>* cancel) {
  validate(c);
  const auto t0 = std::chrono::steady_clock::now();
  const synth::DesignSpace ds(estimated);
  if (!(running.dims == ds.dims()))
    throw std::invalid_argument("running table " + running.id + " has other dimensions than spec " + estimated.id);
  ds.check(running.options);
  Outcome out;
  synth::Evaluator ev(ds);
  const synth::Evaluation run_eval = ev.evaluate(running.options);
  out.running = run_eval.value;

  synth::SearchSettings st;
  st.population = c.population;
  st.generations = c.generations;
  st.seed = c.seed;
  st.threads = c.threads;
  st.hypervolume_every = c.generations + 1;  // progress hypervolume is not needed
  if (cancel)
    st.on_generation = [cancel](const synth::SearchProgress&) {
      if (cancel->load()) throw Cancelled{};
    };
  // The search sees a cancel only after its first generation (2 x population evaluations:
  // 4000 for a 2000-member population, ~10 s under ThreadSanitizer here), so one requested
  // during the set-up above is honoured before it starts.
  if (cancel && cancel->load()) {
    out.cancelled = true;
    out.reason = "cancelled before the search started; running table kept";
    return out;
  }
  synth::SearchResult res;
  try {
    res = synth::nsga2(ds, st);
  } catch (const Cancelled&) {
    out.cancelled = true;
    out.reason = "cancelled before the search finished; running table kept";
    return out;
  }
  out.front_size = static_cast<int>(res.front.size());
  out.evaluations += res.stats.evaluations;

  // The swap rule, all under the estimate and with the certified bounds of both evaluations
  // counted against the candidate: risk lower by the required fraction; nuisance at most
  // (1 + max_nuisance_increase) and progress at least (1 - max_progress_loss) times the
  // running table's; the user's bounds. Then the knee among the eligible members.
  const double nuisance_cap =
      run_eval.value[0] * (1 + c.max_nuisance_increase) + c.tolerance * std::max(run_eval.value[0], 1.0);
  const double progress_floor =
      run_eval.value[1] * (1 - c.max_progress_loss) - c.tolerance * std::max(run_eval.value[1], 1.0);
  const double risk_cap = run_eval.value[2] * (1 - c.min_risk_improvement);
  auto eligible_point = [&](const std::array<double, 3>& v, const std::array<double, 3>& b) {
    return v[0] + b[0] + run_eval.bound[0] <= nuisance_cap && v[1] - b[1] - run_eval.bound[1] >= progress_floor &&
           v[2] + b[2] + run_eval.bound[2] <= risk_cap;
  };
  std::vector<synth::Individual> eligible;
  auto candidates = res.front;
  // The running table's neighbourhood as well: a small search rarely lands next to a table
  // found by a large one, so from the running table, repeatedly take the single-option change
  // with the lowest risk among those within the nuisance cap and progress floor (exact evaluations).
  {
    synth::Individual cur;
    cur.options = running.options;
    cur.value = run_eval.value;
    cur.bound = run_eval.bound;
    const int C = ds.combinations();
    for (int step = 0; step < c.local_steps; ++step) {
      if (cancel && cancel->load()) {
        out.cancelled = true;
        out.reason = "cancelled during the local search; running table kept";
        return out;
      }
      synth::Individual best = cur;
      for (size_t i = 0; i < cur.options.size(); ++i)
        for (int k = 0; k < C; ++k) {
          if (k == cur.options[i]) continue;
          synth::Options o = cur.options;
          o[i] = static_cast<uint16_t>(k);
          const synth::Evaluation e = ev.evaluate(o);
          ++out.evaluations;
          if (e.value[0] <= nuisance_cap && e.value[1] >= progress_floor && e.value[2] < best.value[2]) {
            best.options = std::move(o);
            best.value = e.value;
            best.bound = e.bound;
          }
        }
      if (best.options == cur.options) break;
      cur = best;
      candidates.push_back(cur);
    }
  }
  for (const auto& ind : candidates)
    if (eligible_point(ind.value, ind.bound)) eligible.push_back(ind);
  const int chosen = synth::choose_default(eligible, c.choice);
  out.eligible = static_cast<int>(eligible.size());
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string searched = "search " + std::to_string(c.population) + " x " + std::to_string(c.generations) +
                               " and local search on " + estimated.id + ": front " + std::to_string(out.front_size) +
                               ", " + std::to_string(out.eligible) + " with risk at least " +
                               num(100 * c.min_risk_improvement) + " % lower, nuisance at most " +
                               num(100 * c.max_nuisance_increase) + " % higher and progress at most " +
                               num(100 * c.max_progress_loss) + " % lower than the running table";
  if (chosen < 0) {
    out.reason = searched + (eligible.empty() ? "" : ", none within the user's bounds") + "; running table " +
                 running.id + " kept (under the estimate: " + triple(out.running) + ")";
    return out;
  }
  const auto& best = eligible[static_cast<size_t>(chosen)];
  out.candidate = best.value;
  const uint32_t version = running.version + 1;
  ControllerTable t = synth::make_table(ds, best.options, best.value, "adapted-v" + std::to_string(version));
  t.version = version;
  seal(t);
  if (auto r = validate_for(t, running.dims); !r) throw std::runtime_error("adapted table: " + r.error().message);
  out.table = std::move(t);
  out.accepted = true;
  out.reason = searched + "; chose the knee " + synth::format_options(best.options) + ": under the estimate " +
               triple(out.candidate) + " vs running " + running.id + " v" + std::to_string(running.version) + " " +
               triple(out.running) + " (risk -" + num(100 * (1 - out.candidate[2] / out.running[2])) + " %)";
  return out;
}

BackgroundResynthesis::BackgroundResynthesis(synth::Spec estimated, ControllerTable running, ResynthConfig config) {
  validate(config);
  th_ = std::thread([this, s = std::move(estimated), r = std::move(running), config] {
    Outcome o;
    try {
      o = resynthesise(s, r, config, &cancel_);
    } catch (const std::exception& e) {
      o = Outcome{};
      o.reason = std::string("re-synthesis failed: ") + e.what() + "; running table kept";
    }
    {
      std::lock_guard<std::mutex> g(m_);
      out_ = std::move(o);
    }
    done_ = true;
  });
}

BackgroundResynthesis::~BackgroundResynthesis() {
  cancel_ = true;
  if (th_.joinable()) th_.join();
}

std::optional<Outcome> BackgroundResynthesis::poll() {
  if (!done_) return std::nullopt;
  std::lock_guard<std::mutex> g(m_);
  return out_;
}

Outcome BackgroundResynthesis::wait() {
  if (th_.joinable()) th_.join();
  std::lock_guard<std::mutex> g(m_);
  return out_;
}

}  // namespace safescad::adapt
