#include "safescad/learn/train.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <numeric>
#include <random>

#include "safescad/learn/dnn_design.hpp"
#include "safescad/result.hpp"

namespace safescad::learn {

namespace dnn = analyse::dnn;
using MatC = Eigen::MatrixXf;  // column-major, one column per sample

namespace {
constexpr int kF = analyse::kFeatureCount;
constexpr int kSpeed = static_cast<int>(analyse::Feature::SpeedMeanKmh);

void fit_normalisation(const std::vector<Row>& rows, dnn::Model& m) {
  for (int i = 0; i < kF; ++i) {
    double s = 0, q = 0;
    long n = 0;
    for (const Row& r : rows)
      if (std::isfinite(r.x[static_cast<size_t>(i)]))
        s += r.x[static_cast<size_t>(i)], q += r.x[static_cast<size_t>(i)] * r.x[static_cast<size_t>(i)], ++n;
    const double mean = n ? s / static_cast<double>(n) : 0.0;
    const double var = n ? q / static_cast<double>(n) - mean * mean : 0.0;
    m.mean[static_cast<size_t>(i)] = static_cast<float>(mean);
    // A constant feature (e.g. brake never used) gets sd 1: it then carries no signal.
    m.sd[static_cast<size_t>(i)] = var > 1e-12 ? static_cast<float>(std::sqrt(var)) : 1.0f;
  }
}

struct Net {
  std::vector<MatC> w;
  std::vector<Eigen::VectorXf> b;
};

/// Cross-entropy summed over heads for a batch; fills gradients when g != nullptr.
double loss_and_grad(const Net& net, const MatC& X, const std::vector<std::array<int, 3>>& y,
                     const std::vector<int>& idx, Net* g) {
  const size_t L = net.w.size();
  std::vector<MatC> A(L + 1), Z(L);
  A[0] = X;
  for (size_t l = 0; l < L; ++l) {
    Z[l] = (net.w[l] * A[l]).colwise() + net.b[l];
    A[l + 1] = l + 1 < L ? MatC(Z[l].cwiseMax(0.0f)) : Z[l];
  }
  const long B = X.cols();
  MatC dZ = MatC::Zero(dnn::kOutputs, B);
  double loss = 0;
  for (long c = 0; c < B; ++c) {
    const auto& yc = y[static_cast<size_t>(idx[static_cast<size_t>(c)])];
    for (int h = 0; h < dnn::kHeads; ++h) {
      const int o = dnn::kHeadOffset[static_cast<size_t>(h)], e = dnn::kHeadOffset[static_cast<size_t>(h) + 1];
      float mx = -std::numeric_limits<float>::infinity();
      for (int k = o; k < e; ++k) mx = std::max(mx, A[L](k, c));
      double s = 0;
      for (int k = o; k < e; ++k) s += std::exp(static_cast<double>(A[L](k, c) - mx));
      const int t = o + yc[static_cast<size_t>(h)];
      loss += -(static_cast<double>(A[L](t, c) - mx) - std::log(s));
      for (int k = o; k < e; ++k)
        dZ(k, c) = static_cast<float>(std::exp(static_cast<double>(A[L](k, c) - mx)) / s - (k == t ? 1.0 : 0.0)) /
                   static_cast<float>(B);
    }
  }
  if (g) {
    g->w.resize(L);
    g->b.resize(L);
    for (size_t l = L; l-- > 0;) {
      g->w[l] = dZ * A[l].transpose();
      g->b[l] = dZ.rowwise().sum();
      if (l > 0) {
        MatC dA = net.w[l].transpose() * dZ;
        dZ = dA.cwiseProduct(MatC((Z[l - 1].array() > 0.0f).cast<float>()));
      }
    }
  }
  return loss / static_cast<double>(B);
}

/// IBP loss: (1 - w) nominal CE + w CE of the worst-case logits over x +- eps, with gradients.
double robust_loss_and_grad(const Net& net, const MatC& X, const std::vector<std::array<int, 3>>& y,
                            const std::vector<int>& idx, double eps, double w, Net* g) {
  Net gn;
  const double nominal = loss_and_grad(net, X, y, idx, g ? &gn : nullptr);
  if (eps <= 0.0 || w <= 0.0) {
    if (g) *g = std::move(gn);
    return nominal;
  }
  const size_t L = net.w.size();
  const long B = X.cols();
  // Forward interval propagation in centre/radius form; keep what the backward pass needs.
  std::vector<MatC> mu(L + 1), rad(L + 1), lo(L), hi(L);
  mu[0] = X;
  rad[0] = MatC::Constant(X.rows(), B, static_cast<float>(eps));
  std::vector<MatC> absW(L);
  for (size_t l = 0; l < L; ++l) {
    absW[l] = net.w[l].cwiseAbs();
    MatC m2 = (net.w[l] * mu[l]).colwise() + net.b[l];
    MatC r2 = absW[l] * rad[l];
    if (l + 1 < L) {
      lo[l] = m2 - r2, hi[l] = m2 + r2;
      const MatC alo = lo[l].cwiseMax(0.0f), ahi = hi[l].cwiseMax(0.0f);
      mu[l + 1] = 0.5f * (ahi + alo), rad[l + 1] = 0.5f * (ahi - alo);
    } else {
      mu[L] = m2, rad[L] = r2;
    }
  }
  MatC dmu = MatC::Zero(dnn::kOutputs, B), drad = MatC::Zero(dnn::kOutputs, B);
  double worst = 0;
  for (long c = 0; c < B; ++c) {
    const auto& yc = y[static_cast<size_t>(idx[static_cast<size_t>(c)])];
    for (int h = 0; h < dnn::kHeads; ++h) {
      const int o = dnn::kHeadOffset[static_cast<size_t>(h)], e = dnn::kHeadOffset[static_cast<size_t>(h) + 1];
      const int t = o + yc[static_cast<size_t>(h)];
      float z[dnn::kOutputs] = {};
      float mx = -std::numeric_limits<float>::infinity();
      for (int k = o; k < e; ++k) z[k] = mu[L](k, c) + (k == t ? -1.0f : 1.0f) * rad[L](k, c), mx = std::max(mx, z[k]);
      double s = 0;
      for (int k = o; k < e; ++k) s += std::exp(static_cast<double>(z[k] - mx));
      worst += -(static_cast<double>(z[t] - mx) - std::log(s));
      for (int k = o; k < e; ++k) {
        const float dz = static_cast<float>(std::exp(static_cast<double>(z[k] - mx)) / s - (k == t ? 1.0 : 0.0)) /
                         static_cast<float>(B);
        dmu(k, c) = dz, drad(k, c) = (k == t ? -1.0f : 1.0f) * dz;
      }
    }
  }
  if (g) {
    g->w.resize(L);
    g->b.resize(L);
    for (size_t l = L; l-- > 0;) {
      // mu' = W mu + b, r' = |W| r.
      const MatC sgn = net.w[l].unaryExpr([](float v) { return v > 0.0f ? 1.0f : (v < 0.0f ? -1.0f : 0.0f); });
      g->w[l] = dmu * mu[l].transpose() + sgn.cwiseProduct(drad * rad[l].transpose());
      g->b[l] = dmu.rowwise().sum();
      if (l == 0) break;
      const MatC dm = net.w[l].transpose() * dmu, dr = absW[l].transpose() * drad;
      // mu = (relu(hi) + relu(lo)) / 2, r = (relu(hi) - relu(lo)) / 2 of the layer below.
      const MatC dhi = (0.5f * (dm + dr)).cwiseProduct(MatC((hi[l - 1].array() > 0.0f).cast<float>()));
      const MatC dlo = (0.5f * (dm - dr)).cwiseProduct(MatC((lo[l - 1].array() > 0.0f).cast<float>()));
      dmu = dhi + dlo, drad = dhi - dlo;
    }
    const float a = static_cast<float>(1.0 - w), b = static_cast<float>(w);
    for (size_t l = 0; l < L; ++l) g->w[l] = a * gn.w[l] + b * g->w[l], g->b[l] = a * gn.b[l] + b * g->b[l];
  }
  return (1.0 - w) * nominal + w * worst / static_cast<double>(B);
}

MatC gather(const std::vector<dnn::Input>& x, const std::vector<int>& idx) {
  MatC X(kF, static_cast<long>(idx.size()));
  for (size_t c = 0; c < idx.size(); ++c) X.col(static_cast<long>(c)) = x[static_cast<size_t>(idx[c])];
  return X;
}
}  // namespace

Encoded encode(const std::vector<Row>& rows, const dnn::Model& m) {
  Encoded e;
  e.x.reserve(rows.size());
  for (const Row& r : rows) {
    dnn::Input x;
    for (int i = 0; i < kF; ++i)
      x(i) = std::isfinite(r.x[static_cast<size_t>(i)])
                 ? static_cast<float>((r.x[static_cast<size_t>(i)] - m.mean[static_cast<size_t>(i)]) /
                                      m.sd[static_cast<size_t>(i)])
                 : 0.0f;
    e.x.push_back(x);
    e.y.push_back(classes(r, m.labels));
  }
  return e;
}

dnn::Model train(const std::vector<Row>& tr, const std::vector<Row>& va, const TrainSettings& s, TrainReport* rep) {
  if (tr.empty() || va.empty()) throw StartupError("train: empty training or validation set");
  dnn::Model m;
  m.version = s.version;
  fit_normalisation(tr, m);
  m.labels = fit_label_info(tr);
  const Encoded et = encode(tr, m), ev = encode(va, m);
  std::mt19937_64 rng(s.seed);
  Net net;
  int in = kF;
  std::vector<int> widths = s.hidden;
  widths.push_back(dnn::kOutputs);
  for (int w : widths) {
    std::normal_distribution<float> N(0.0f, std::sqrt(2.0f / static_cast<float>(in)));
    MatC W(w, in);
    for (long i = 0; i < W.size(); ++i) W.data()[i] = N(rng);
    net.w.push_back(W);
    net.b.push_back(Eigen::VectorXf::Zero(w));
    in = w;
  }
  Net m1, v1;
  for (size_t l = 0; l < net.w.size(); ++l) {
    m1.w.push_back(MatC::Zero(net.w[l].rows(), net.w[l].cols()));
    v1.w.push_back(MatC::Zero(net.w[l].rows(), net.w[l].cols()));
    m1.b.push_back(Eigen::VectorXf::Zero(net.b[l].size()));
    v1.b.push_back(Eigen::VectorXf::Zero(net.b[l].size()));
  }
  std::vector<int> order(et.x.size()), vidx(ev.x.size());
  std::iota(order.begin(), order.end(), 0);
  std::iota(vidx.begin(), vidx.end(), 0);
  const MatC XV = gather(ev.x, vidx);
  const float b1 = 0.9f, b2 = 0.999f, epsA = 1e-8f, lr = static_cast<float>(s.learning_rate);
  long step = 0;
  Net best = net;
  double best_loss = std::numeric_limits<double>::infinity();
  int best_epoch = 0, epoch = 0;
  const bool robust = s.robust_eps > 0.0;
  for (epoch = 1; epoch <= s.max_epochs; ++epoch) {
    // IBP schedule: eps and the robust weight ramp up linearly, then stay.
    const double ramp = robust ? std::min(1.0, static_cast<double>(epoch) / std::max(1, s.robust_ramp_epochs)) : 0.0;
    const double eps = s.robust_eps * ramp, wr = s.robust_weight * ramp;
    std::shuffle(order.begin(), order.end(), rng);
    for (size_t start = 0; start < order.size(); start += static_cast<size_t>(s.batch)) {
      std::vector<int> idx(
          order.begin() + static_cast<long>(start),
          order.begin() + static_cast<long>(std::min(order.size(), start + static_cast<size_t>(s.batch))));
      Net g;
      robust_loss_and_grad(net, gather(et.x, idx), et.y, idx, eps, wr, &g);
      ++step;
      const float c1 = 1.0f - std::pow(b1, static_cast<float>(step)),
                  c2 = 1.0f - std::pow(b2, static_cast<float>(step));
      for (size_t l = 0; l < net.w.size(); ++l) {
        g.w[l] += static_cast<float>(s.weight_decay) * net.w[l];
        m1.w[l] = b1 * m1.w[l] + (1 - b1) * g.w[l];
        v1.w[l] = b2 * v1.w[l] + (1 - b2) * g.w[l].cwiseProduct(g.w[l]);
        net.w[l].array() -= lr * (m1.w[l].array() / c1) / ((v1.w[l].array() / c2).sqrt() + epsA);
        m1.b[l] = b1 * m1.b[l] + (1 - b1) * g.b[l];
        v1.b[l] = b2 * v1.b[l] + (1 - b2) * g.b[l].cwiseProduct(g.b[l]);
        net.b[l].array() -= lr * (m1.b[l].array() / c1) / ((v1.b[l].array() / c2).sqrt() + epsA);
      }
    }
    const double vl = robust_loss_and_grad(net, XV, ev.y, vidx, eps, wr, nullptr);
    if (robust && ramp < 1.0) {  // the loss changes with the schedule: select after the ramp only
      best = net, best_epoch = epoch;
    } else if (vl < best_loss - 1e-5) {
      best_loss = vl, best = net, best_epoch = epoch;
    } else if (epoch - best_epoch >= s.patience) {
      break;
    }
  }
  for (size_t l = 0; l < best.w.size(); ++l) {
    dnn::Layer ly;
    ly.w = best.w[l];
    ly.b = best.b[l];
    m.layers.push_back(std::move(ly));
  }
  if (rep) *rep = TrainReport{std::min(epoch, s.max_epochs), best_epoch, best_loss};
  std::string hid;
  for (int h : s.hidden) hid += (hid.empty() ? "" : "x") + std::to_string(h);
  m.provenance = "trained: " + std::to_string(tr.size()) + " rows, hidden " + (hid.empty() ? "none" : hid) + ", seed " +
                 std::to_string(s.seed) + ", best epoch " + std::to_string(best_epoch) + ", validation loss " +
                 std::to_string(best_loss) +
                 (robust ? ", IBP eps " + std::to_string(s.robust_eps) + " weight " + std::to_string(s.robust_weight) +
                               " ramp " + std::to_string(s.robust_ramp_epochs) + " epochs"
                         : std::string());
  if (std::string p = m.check(); !p.empty()) throw StartupError("trained model is invalid: " + p);
  return m;
}

double interval_gap(const dnn::Model& m, const std::vector<dnn::Input>& x, double eps) {
  double sum = 0;
  for (const auto& xi : x) {
    dnn::Vec lo = xi.array() - static_cast<float>(eps), hi = xi.array() + static_cast<float>(eps);
    for (size_t l = 0; l < m.layers.size(); ++l) {
      const auto& W = m.layers[l].w;
      const dnn::Vec c = 0.5f * (lo + hi), r = 0.5f * (hi - lo);
      const dnn::Vec mc = W * c + m.layers[l].b, mr = W.cwiseAbs() * r;
      lo = mc - mr, hi = mc + mr;
      if (l + 1 < m.layers.size()) lo = lo.cwiseMax(0.0f), hi = hi.cwiseMax(0.0f);
    }
    sum += static_cast<double>((hi - lo).sum());
  }
  return sum / static_cast<double>(std::max<size_t>(1, x.size()));
}

std::array<double, 3> accuracy(const dnn::Model& m, const Encoded& e, const dnn::Int8Model* q) {
  std::array<double, 3> hit{};
  for (size_t i = 0; i < e.x.size(); ++i) {
    dnn::Decision d;
    if (q) {
      d = q->decide(e.x[i]);
    } else {
      const dnn::Vec z = m.logits(e.x[i]);
      d = dnn::decide(z.data());
    }
    for (int h = 0; h < 3; ++h)
      hit[static_cast<size_t>(h)] += d.cls[static_cast<size_t>(h)] == e.y[i][static_cast<size_t>(h)];
  }
  for (double& h : hit) h /= std::max<double>(1.0, static_cast<double>(e.x.size()));
  return hit;
}

namespace {
/// The widened box a cell is certified on: wider than lo - r .. hi + r by a relative margin
/// so the float rounding of the run time's comparisons cannot admit an unproved point.
std::pair<dnn::Input, dnn::Input> widened(const dnn::Input& lo, const dnn::Input& hi, double r) {
  const float e = static_cast<float>(dnn::widened_radius(r));
  return {lo.array() - e, hi.array() + e};
}
}  // namespace

namespace {
/// The largest w in [0, max_w] for which ok(w) holds, by bisection over `steps` halvings
/// (ok is taken as monotone: a proof on a box holds on every smaller box).
template <class Ok>
double largest_certified_halfwidth(const Ok& ok, double max_w, int steps) {
  double a = 0, b = max_w;
  if (ok(b)) return b;
  for (int k = 0; k < steps; ++k) {
    const double mid = 0.5 * (a + b);
    (ok(mid) ? a : b) = mid;
  }
  return a;
}
}  // namespace

std::vector<dnn::ClassSets> level_sets(const dnn::Model& m, const std::vector<dnn::Decision>& seen, float speed_lo,
                                       float speed_hi, const dnn::AttentivenessThresholds& t) {
  const double mean = m.mean[static_cast<size_t>(kSpeed)], sd = m.sd[static_cast<size_t>(kSpeed)];
  const double vlo = static_cast<double>(speed_lo) * sd + mean, vhi = static_cast<double>(speed_hi) * sd + mean;
  const bool missing = speed_lo <= 0.0f && 0.0f <= speed_hi;
  std::vector<std::pair<int, dnn::ClassSets>> cand;
  for (unsigned im = 1; im < 4; ++im)
    for (unsigned tm = 1; tm < 8; ++tm)
      for (unsigned qm = 1; qm < 8; ++qm) {
        const dnn::ClassSets cs{static_cast<uint8_t>(im), static_cast<uint8_t>(tm), static_cast<uint8_t>(qm)};
        if (!std::all_of(seen.begin(), seen.end(), [&](const dnn::Decision& e) { return dnn::contains(cs, e); }))
          continue;
        const Level l = dnn::uniform_level(cs, m.labels, vlo, vhi, t);
        if (l == Level::Unknown) continue;
        if (missing && dnn::uniform_level(cs, m.labels, t.speeds_kmh[1], t.speeds_kmh[1], t) != l) continue;
        cand.emplace_back(std::popcount(im) * std::popcount(tm) * std::popcount(qm), cs);
      }
  std::stable_sort(cand.begin(), cand.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<dnn::ClassSets> out;
  for (const auto& c : cand) out.push_back(c.second);
  return out;
}

double certified_halfwidth_level(const dnn::Model& m, const dnn::Int8Model& q, const dnn::Input& x,
                                 const dnn::AttentivenessThresholds& t, double max_w, int steps,
                                 long exhaustive_points) {
  const dnn::Decision d = q.decide(x);
  auto ok = [&](double w) {
    const dnn::Input lo = x.array() - static_cast<float>(w), hi = x.array() + static_cast<float>(w);
    const auto sets = level_sets(m, {d}, lo(kSpeed), hi(kSpeed), t);
    for (size_t k = 0; k < sets.size() && k < 3; ++k)
      if (q.certify_linear(lo, hi, sets[k]).certified ||
          (exhaustive_points > 0 && certify_exhaustive(q, lo, hi, sets[k], exhaustive_points).value_or(false)))
        return true;
    return false;
  };
  return largest_certified_halfwidth(ok, max_w, steps);
}

dnn::Regions verify(const dnn::Model& m, const dnn::Int8Model& q, const std::vector<dnn::Input>& x,
                    const VerifySettings& s, VerifyReport* rep) {
  if (x.empty()) throw StartupError("verify: no training inputs");
  dnn::Regions reg;
  reg.model_version = m.version;
  reg.radius = static_cast<float>(s.radius);
  std::vector<dnn::Decision> dec(x.size());
  for (size_t i = 0; i < x.size(); ++i) dec[i] = q.decide(x[i]);
  VerifyReport R;
  const float inf = std::numeric_limits<float>::infinity();
  // Beyond +-127.5 steps every input quantises like the clamp value: the finite extent of
  // a cell (for midpoint splits and the decision of an empty cell) is clipped there. The
  // proofs use the unclipped cell, whose quantised bounds are the same.
  const float step = q.input_step(), lim = 127.5f * step;
  struct Cell {
    int node, depth;
    dnn::Input lo, hi;  // the half-open cell lo <= x < hi of the tree (+-inf at the root)
    std::vector<int> idx;
  };
  std::deque<Cell> queue;  // breadth first: the node budget refines the whole space evenly
  Cell root{0, 0, dnn::Input::Constant(-inf), dnn::Input::Constant(inf), {}};
  root.idx.resize(x.size());
  std::iota(root.idx.begin(), root.idx.end(), 0);
  reg.nodes.emplace_back();
  queue.push_back(std::move(root));
  long covered = 0;
  while (!queue.empty()) {
    Cell c = std::move(queue.front());
    queue.pop_front();
    const dnn::Input clo = c.lo.cwiseMax(-lim), chi = c.hi.cwiseMin(lim);
    // The decision to prove: the cell's training inputs' if they all agree (the most common
    // one otherwise, for the split choice); an empty cell's centre's.
    dnn::Decision d;
    bool uniform = true;
    std::vector<dnn::Decision> seen;
    if (c.idx.empty()) {
      d = q.decide(0.5f * (clo + chi));
      seen.push_back(d);
    } else {
      std::map<int, int> votes;
      for (int i : c.idx) {
        const auto& k = dec[static_cast<size_t>(i)].cls;
        ++votes[9 * k[0] + 3 * k[1] + k[2]];
      }
      auto best = std::max_element(votes.begin(), votes.end(), [](auto& a, auto& b) { return a.second < b.second; });
      d.cls = {best->first / 9, best->first / 3 % 3, best->first % 3};
      uniform = votes.size() == 1;
      for (const auto& [code, n] : votes) seen.push_back(dnn::Decision{{code / 9, code / 3 % 3, code % 3}});
    }
    const auto [lo, hi] = widened(c.lo, c.hi, s.radius);
    // The sets to prove, largest first: level mode, every product set holding all decisions
    // seen in the cell whose decisions map to one level at the widened cell's speeds (and at
    // the assumed speed of a missing speed feature, normalised 0, if the cell holds 0);
    // decision mode, the single decision of a uniform cell.
    std::vector<dnn::ClassSets> sets;
    if (s.level) {
      sets = level_sets(m, seen, lo(kSpeed), hi(kSpeed), s.thresholds);
      if (static_cast<int>(sets.size()) > s.candidates) sets.resize(static_cast<size_t>(s.candidates));
    } else if (uniform) {
      sets.push_back(dnn::only(d));
    }
    bool ok = false;
    dnn::ClassSets proved{};
    dnn::Int8Model::LinearBound lb;
    bool have_lb = false;
    if (!sets.empty()) ++R.bound_calls;
    for (const auto& cs : sets) {
      ok = cs == dnn::only(d) && q.certify(lo, hi, d);
      if (!ok) {
        const auto b = q.certify_linear(lo, hi, cs);
        if (!have_lb || b.worst_margin > lb.worst_margin) lb = b;  // the closest attempt guides the split
        have_lb = true, ok = b.certified;
      }
      if (!ok && s.exhaustive_points > 0) {
        const auto ex = certify_exhaustive(q, lo, hi, cs, s.exhaustive_points);
        ok = ex.value_or(false);
        R.exhaustive_calls += ex.has_value();
      }
      if (ok) {
        proved = cs;
        break;
      }
    }
    dnn::Regions::Node& nd = reg.nodes[static_cast<size_t>(c.node)];
    if (ok) {
      nd.certified = true, nd.allowed = proved;
      R.set_leaves += proved != dnn::only(d);
      covered += static_cast<long>(c.idx.size());
      continue;
    }
    // Empty cells are tried once (held-out inputs are rare where training inputs are).
    if (c.idx.empty() || c.depth >= s.max_depth || static_cast<long>(reg.nodes.size()) + 2 > s.max_nodes) continue;
    if (!have_lb) lb = q.certify_linear(lo, hi, d);  // for the split choice only
    // Dimensions by how much their width loosens the failing bound.
    std::array<int, kF> dims;
    std::iota(dims.begin(), dims.end(), 0);
    std::stable_sort(dims.begin(), dims.end(), [&](int a, int b) {
      return lb.split_score[static_cast<size_t>(a)] > lb.split_score[static_cast<size_t>(b)];
    });
    int dim = -1;
    float thr = 0;
    if (static_cast<int>(c.idx.size()) >= 2 * s.min_points) {
      // Enough data: the first such dimension whose inputs are not all equal, at their median.
      std::vector<float> v(c.idx.size());
      for (int cand : dims) {
        for (size_t k = 0; k < c.idx.size(); ++k) v[k] = x[static_cast<size_t>(c.idx[k])](cand);
        std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
        float t = v[v.size() / 2];
        const float mn = *std::min_element(v.begin(), v.end());
        if (t == mn) {  // many equal values (e.g. missing = 0): split just above them
          float next = inf;
          for (float u : v)
            if (u > mn) next = std::min(next, u);
          if (next == inf) continue;  // all equal in this dimension
          t = next;
        }
        dim = cand, thr = t;
        break;
      }
    }
    if (dim < 0) {
      // Few inputs (or all equal): halve the cell's finite extent in the first such
      // dimension at least two quantisation steps wide (refinement towards the boundary).
      for (int cand : dims) {
        if (chi(cand) - clo(cand) < 2.0f * step) continue;
        dim = cand, thr = 0.5f * (clo(cand) + chi(cand));
        ++R.midpoint_splits;
        break;
      }
    }
    if (dim < 0) continue;
    const int left = static_cast<int>(reg.nodes.size());
    nd.dim = dim, nd.threshold = thr, nd.left = left;  // nd is not used after the push_back below
    reg.nodes.emplace_back();
    reg.nodes.emplace_back();
    Cell a{left, c.depth + 1, c.lo, c.hi, {}}, b{left + 1, c.depth + 1, c.lo, c.hi, {}};
    a.hi(dim) = thr, b.lo(dim) = thr;
    for (int i : c.idx) (x[static_cast<size_t>(i)](dim) < thr ? a.idx : b.idx).push_back(i);
    queue.push_back(std::move(a));
    queue.push_back(std::move(b));
  }
  R.nodes = static_cast<long>(reg.nodes.size());
  for (const auto& n : reg.nodes) R.leaves += n.dim < 0;
  R.certified_leaves = static_cast<long>(reg.certified_leaves());
  R.train_coverage = static_cast<double>(covered) / static_cast<double>(x.size());
  if (rep) *rep = R;
  return reg;
}

double pointwise_certified_share(const dnn::Int8Model& q, const std::vector<dnn::Input>& x, double radius) {
  long ok = 0;
  for (const auto& xi : x) {
    const auto [lo, hi] = widened(xi, xi, radius);
    const dnn::Decision d = q.decide(xi);
    ok += q.certify(lo, hi, d) || q.certify_linear(lo, hi, d).certified;
  }
  return static_cast<double>(ok) / static_cast<double>(std::max<size_t>(1, x.size()));
}

double certified_halfwidth(const dnn::Int8Model& q, const dnn::Input& x, double max_w, int steps,
                           long exhaustive_points) {
  const dnn::Decision d = q.decide(x);
  auto ok = [&](double w) {
    const dnn::Input lo = x.array() - static_cast<float>(w), hi = x.array() + static_cast<float>(w);
    return q.certify(lo, hi, d) || q.certify_linear(lo, hi, d).certified ||
           (exhaustive_points > 0 && certify_exhaustive(q, lo, hi, d, exhaustive_points).value_or(false));
  };
  return largest_certified_halfwidth(ok, max_w, steps);
}

}  // namespace safescad::learn
