#include "safescad/learn/train.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "safescad/result.hpp"

namespace safescad::learn {

namespace dnn = analyse::dnn;
using MatC = Eigen::MatrixXf;  // column-major, one column per sample

namespace {
constexpr int kF = analyse::kFeatureCount;

void fit_normalisation(const std::vector<Row>& rows, dnn::Model& m) {
  for (int i = 0; i < kF; ++i) {
    double s = 0, q = 0;
    long n = 0;
    for (const Row& r : rows)
      if (std::isfinite(r.x[static_cast<size_t>(i)])) s += r.x[static_cast<size_t>(i)], q += r.x[static_cast<size_t>(i)] * r.x[static_cast<size_t>(i)], ++n;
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
double loss_and_grad(const Net& net, const MatC& X, const std::vector<std::array<int, 3>>& y, const std::vector<int>& idx,
                     Net* g) {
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
        dZ(k, c) = static_cast<float>(std::exp(static_cast<double>(A[L](k, c) - mx)) / s - (k == t ? 1.0 : 0.0)) / static_cast<float>(B);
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
                 ? static_cast<float>((r.x[static_cast<size_t>(i)] - m.mean[static_cast<size_t>(i)]) / m.sd[static_cast<size_t>(i)])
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
  for (epoch = 1; epoch <= s.max_epochs; ++epoch) {
    std::shuffle(order.begin(), order.end(), rng);
    for (size_t start = 0; start < order.size(); start += static_cast<size_t>(s.batch)) {
      std::vector<int> idx(order.begin() + static_cast<long>(start),
                           order.begin() + static_cast<long>(std::min(order.size(), start + static_cast<size_t>(s.batch))));
      Net g;
      loss_and_grad(net, gather(et.x, idx), et.y, idx, &g);
      ++step;
      const float c1 = 1.0f - std::pow(b1, static_cast<float>(step)), c2 = 1.0f - std::pow(b2, static_cast<float>(step));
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
    const double vl = loss_and_grad(net, XV, ev.y, vidx, nullptr);
    if (vl < best_loss - 1e-5) {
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
  m.provenance = "trained: " + std::to_string(tr.size()) + " rows, hidden " + (hid.empty() ? "none" : hid) +
                 ", seed " + std::to_string(s.seed) + ", best epoch " + std::to_string(best_epoch) +
                 ", validation loss " + std::to_string(best_loss);
  if (std::string p = m.check(); !p.empty()) throw StartupError("trained model is invalid: " + p);
  return m;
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
    for (int h = 0; h < 3; ++h) hit[static_cast<size_t>(h)] += d.cls[static_cast<size_t>(h)] == e.y[i][static_cast<size_t>(h)];
  }
  for (double& h : hit) h /= std::max<double>(1.0, static_cast<double>(e.x.size()));
  return hit;
}

std::vector<dnn::Input> kmeans(const std::vector<dnn::Input>& x, int k, int iterations, uint64_t seed) {
  if (x.empty() || k < 1) throw StartupError("kmeans: need data and k >= 1");
  std::mt19937_64 rng(seed);
  std::vector<dnn::Input> c;
  c.push_back(x[std::uniform_int_distribution<size_t>(0, x.size() - 1)(rng)]);
  std::vector<float> d2(x.size(), std::numeric_limits<float>::infinity());
  while (static_cast<int>(c.size()) < k) {
    double total = 0;
    for (size_t i = 0; i < x.size(); ++i) d2[i] = std::min(d2[i], (x[i] - c.back()).squaredNorm()), total += d2[i];
    if (!(total > 0)) break;
    double u = std::uniform_real_distribution<double>(0.0, total)(rng);
    size_t pick = 0;
    for (; pick + 1 < x.size(); ++pick)
      if ((u -= d2[pick]) <= 0) break;
    c.push_back(x[pick]);
  }
  std::vector<int> assign(x.size(), 0);
  for (int it = 0; it < iterations; ++it) {
    bool changed = false;
    for (size_t i = 0; i < x.size(); ++i) {
      int best = 0;
      float bd = std::numeric_limits<float>::infinity();
      for (size_t j = 0; j < c.size(); ++j) {
        const float dd = (x[i] - c[j]).squaredNorm();
        if (dd < bd) bd = dd, best = static_cast<int>(j);
      }
      changed |= assign[i] != best;
      assign[i] = best;
    }
    std::vector<dnn::Input> sum(c.size(), dnn::Input::Zero());
    std::vector<int> n(c.size(), 0);
    for (size_t i = 0; i < x.size(); ++i) sum[static_cast<size_t>(assign[i])] += x[i], ++n[static_cast<size_t>(assign[i])];
    for (size_t j = 0; j < c.size(); ++j)
      if (n[j] > 0) c[j] = sum[j] / static_cast<float>(n[j]);
    if (!changed && it > 0) break;
  }
  return c;
}

dnn::Regions verify(const dnn::Model& m, const dnn::Int8Model& q, const std::vector<dnn::Input>& train_x,
                    const VerifySettings& s, std::vector<double>* all_eps) {
  dnn::Regions r;
  r.model_version = m.version;
  for (const dnn::Input& c : kmeans(train_x, s.clusters, s.iterations, s.seed)) {
    const dnn::Decision d = q.decide(c);
    // The certified box is a little wider than the stored one, so the run time's float
    // test |x - c| <= eps (its own rounding) can never admit a point outside what was proved.
    auto ok = [&](double eps) {
      const dnn::Input e = dnn::Input::Constant(static_cast<float>(eps * 1.0001 + 1e-6));
      if (q.certify(c - e, c + e, d)) return true;
      // IBP could not prove it: small boxes hold few quantised inputs, so run them all (exact).
      return s.exhaustive_points > 0 && q.certify_exhaustive(c - e, c + e, d, s.exhaustive_points).value_or(false);
    };
    double lo = 0, hi = s.max_eps;
    if (ok(hi)) {
      lo = hi;
    } else {
      for (int b = 0; b < s.bisections; ++b) {
        const double mid = 0.5 * (lo + hi);
        (ok(mid) ? lo : hi) = mid;
      }
    }
    const float eps = static_cast<float>(lo);
    if (all_eps) all_eps->push_back(eps);
    if (eps > 0) r.boxes.push_back({c, eps, d});
  }
  return r;
}

}  // namespace safescad::learn
