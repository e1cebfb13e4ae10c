#include "snn/critic.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "snn/detail/eigen_ops.h"

namespace casrl::snn {

using detail::Lin;
using detail::Mat;

namespace {

Lin lin_idx(int w, int b, int out, int in) {
  Lin l;
  l.w = w;
  l.b = b;
  l.out = out;
  l.in = in;
  return l;
}

template <class S>
Lin add_linear(ParamSet<S>& ps, const std::string& name, int out, int in, bool bias = true) {
  const double bd = 1.0 / std::sqrt(static_cast<double>(in));
  const int w = ps.add(name + ".weight", {out, in}, -bd, bd);
  const int b = bias ? ps.add(name + ".bias", {out}, -bd, bd) : -1;
  return lin_idx(w, b, out, in);
}

struct LNIdx {
  int w = -1, b = -1;
};
template <class S>
LNIdx add_ln(ParamSet<S>& ps, const std::string& name, int E) {
  LNIdx l;
  l.w = ps.add(name + ".weight", {E}, 1.0, 1.0);
  l.b = ps.add(name + ".bias", {E}, 0.0, 0.0);
  return l;
}

struct GateIdx {
  int bg = -1;
  Lin Wr, Ur, Wz, Uz, Wg, Ug;
};
template <class S>
GateIdx add_gate(ParamSet<S>& ps, const std::string& name, int E, double gate_bias) {
  GateIdx g;
  g.bg = ps.add(name + ".bg", {E}, gate_bias, gate_bias);
  g.Wr = add_linear(ps, name + ".Wr", E, E, false);
  g.Ur = add_linear(ps, name + ".Ur", E, E, false);
  g.Wz = add_linear(ps, name + ".Wz", E, E, false);
  g.Uz = add_linear(ps, name + ".Uz", E, E, false);
  g.Wg = add_linear(ps, name + ".Wg", E, E, false);
  g.Ug = add_linear(ps, name + ".Ug", E, E, false);
  return g;
}

template <class S>
struct LNCache {
  Mat<S> xhat;
  std::vector<S> rstd;
};

template <class S>
void ln_forward(const ParamSet<S>& ps, const LNIdx& l, S eps, const Mat<S>& x, LNCache<S>& c, Mat<S>& y) {
  const Eigen::Index E = x.rows(), n = x.cols();
  c.xhat.resize(E, n);
  c.rstd.resize(static_cast<std::size_t>(n));
  y.resize(E, n);
  const auto w = detail::bvec(ps, l.w, static_cast<int>(E));
  const auto b = detail::bvec(ps, l.b, static_cast<int>(E));
  for (Eigen::Index j = 0; j < n; ++j) {
    const S mean = x.col(j).mean();
    const S var = (x.col(j).array() - mean).square().mean();
    const S rstd = S(1) / std::sqrt(var + eps);
    c.rstd[static_cast<std::size_t>(j)] = rstd;
    c.xhat.col(j) = (x.col(j).array() - mean) * rstd;
    y.col(j) = (c.xhat.col(j).array() * w.array() + b.array()).matrix();
  }
}

template <class S>
void ln_backward(ParamSet<S>& ps, const LNIdx& l, const LNCache<S>& c, const Mat<S>& gy, Mat<S>& gx) {
  const Eigen::Index E = gy.rows(), n = gy.cols();
  const auto w = detail::bvec(ps, l.w, static_cast<int>(E));
  auto gw = detail::gvec(ps, l.w, static_cast<int>(E));
  auto gb = detail::gvec(ps, l.b, static_cast<int>(E));
  gx.resize(E, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    gw.array() += gy.col(j).array() * c.xhat.col(j).array();
    gb += gy.col(j);
    const auto gxh = (gy.col(j).array() * w.array()).eval();
    const S m1 = gxh.mean();
    const S m2 = (gxh * c.xhat.col(j).array()).mean();
    gx.col(j) = (c.rstd[static_cast<std::size_t>(j)] * (gxh - m1 - c.xhat.col(j).array() * m2)).matrix();
  }
}

template <class S>
struct DGateCache {
  Mat<S> r, z, h, rx, o;
};

template <class S>
S sigmoid(S v) {
  return S(1) / (S(1) + std::exp(-v));
}

// GRU-style gate: r = sig(Wr y + Ur x), z = sig(Wz y + Uz x - bg), h = tanh(Wg y + Ug (r x)), o = (1-z) x + z h.
template <class S>
void dgate_forward(const ParamSet<S>& ps, const GateIdx& g, const Mat<S>& x, const Mat<S>& y, DGateCache<S>& c) {
  using detail::W;
  const Eigen::Index E = x.rows();
  c.r.noalias() = W(ps, g.Wr) * y;
  c.r.noalias() += W(ps, g.Ur) * x;
  c.r = c.r.unaryExpr([](S v) { return sigmoid(v); });
  c.z.noalias() = W(ps, g.Wz) * y;
  c.z.noalias() += W(ps, g.Uz) * x;
  c.z.colwise() -= detail::bvec(ps, g.bg, static_cast<int>(E));
  c.z = c.z.unaryExpr([](S v) { return sigmoid(v); });
  c.rx = c.r.cwiseProduct(x);
  c.h.noalias() = W(ps, g.Wg) * y;
  c.h.noalias() += W(ps, g.Ug) * c.rx;
  c.h = c.h.array().tanh().matrix();
  c.o = ((S(1) - c.z.array()) * x.array() + c.z.array() * c.h.array()).matrix();
}

template <class S>
struct DGateScratch {
  Mat<S> gz, ghp, grx, grp;
};

template <class S>
void dgate_backward(ParamSet<S>& ps, const GateIdx& g, const Mat<S>& x, const Mat<S>& y, const DGateCache<S>& c,
                    const Mat<S>& go, Mat<S>& gx, Mat<S>& gy, DGateScratch<S>& sc) {
  using detail::gW;
  using detail::W;
  const Eigen::Index E = x.rows();
  Mat<S>& gz = sc.gz;
  Mat<S>& ghp = sc.ghp;
  gz = (go.array() * (c.h.array() - x.array()) * c.z.array() * (S(1) - c.z.array())).matrix();
  ghp = (go.array() * c.z.array() * (S(1) - c.h.array().square())).matrix();
  gx = (go.array() * (S(1) - c.z.array())).matrix();
  gW(ps, g.Wg).noalias() += ghp * y.transpose();
  gW(ps, g.Ug).noalias() += ghp * c.rx.transpose();
  gy.noalias() = W(ps, g.Wg).transpose() * ghp;
  Mat<S>& grx = sc.grx;
  grx.noalias() = W(ps, g.Ug).transpose() * ghp;
  Mat<S>& grp = sc.grp;
  grp = (grx.array() * x.array() * c.r.array() * (S(1) - c.r.array())).matrix();
  gx.array() += grx.array() * c.r.array();
  gW(ps, g.Wz).noalias() += gz * y.transpose();
  gW(ps, g.Uz).noalias() += gz * x.transpose();
  detail::gvec(ps, g.bg, static_cast<int>(E)).noalias() -= detail::row_sums(gz);
  gy.noalias() += W(ps, g.Wz).transpose() * gz;
  gx.noalias() += W(ps, g.Uz).transpose() * gz;
  gW(ps, g.Wr).noalias() += grp * y.transpose();
  gW(ps, g.Ur).noalias() += grp * x.transpose();
  gy.noalias() += W(ps, g.Wr).transpose() * grp;
  gx.noalias() += W(ps, g.Ur).transpose() * grp;
}

template <class S>
void relu(Mat<S>& m) {
  m = m.cwiseMax(S(0));
}
// Gradient through y = ReLU(.) given y (ReLU'(0) = 0).
template <class S>
void relu_back(const Mat<S>& y, Mat<S>& g) {
  g = (y.array() > S(0)).select(g, S(0));
}

}  // namespace

template <class S>
struct Critic<S>::Cache {
  Lin embed, kv, q, proj, mlp1, mlp2, fc1, fc2, out;
  LNIdx ln1, ln2;
  GateIdx g1, g2;

  int B = 0, N_max = 0, P = 0;
  std::vector<int> len, off;
  std::vector<std::size_t> att_off;
  Mat<S> X, Hst, e, x1, kv_o, q_o, u, a1, l2, m1, m, pooled, v1, cat, v2;
  LNCache<S> lc1, lc2;
  DGateCache<S> gc1, gc2;
  std::vector<S> prob;  // softmax weights per (sample, head, i, j <= i)
  bool valid = false;
  // Backward scratch, reused between calls.
  Mat<S> gv, gfc2, gcat, gfc1, gpool, go2, go1, gm, gm1, gl2, tmp, ge, ga1, gu, gkv, gq, gx1, gX;
  DGateScratch<S> gs;
};

template <class S>
Critic<S>::Critic(const CriticConfig& cfg) : cfg_(cfg), cache_(std::make_unique<Cache>()) {
  validate(cfg_);
  const int E = cfg.emb, I = cfg.inner(), M = cfg.mlp_hidden;
  Cache& c = *cache_;
  c.embed = add_linear(ps_, "critic.enc.embed", E, kOtherDim);
  c.ln1 = add_ln(ps_, "critic.enc.ln1", E);
  c.kv = add_linear(ps_, "critic.enc.kv", 2 * I, E);
  c.q = add_linear(ps_, "critic.enc.q", I, E);
  c.proj = add_linear(ps_, "critic.enc.proj", E, I);
  c.g1 = add_gate(ps_, "critic.enc.gate1", E, cfg.gate_bias);
  c.ln2 = add_ln(ps_, "critic.enc.ln2", E);
  c.mlp1 = add_linear(ps_, "critic.enc.mlp1", M, E);
  c.mlp2 = add_linear(ps_, "critic.enc.mlp2", E, M);
  c.g2 = add_gate(ps_, "critic.enc.gate2", E, cfg.gate_bias);
  c.fc1 = add_linear(ps_, "critic.fc1", cfg.fc1, E);
  c.fc2 = add_linear(ps_, "critic.fc2", cfg.fc2, kHostDim + cfg.fc1);
  c.out = add_linear(ps_, "critic.out", 1, cfg.fc2);
}

template <class S>
Critic<S>::~Critic() = default;
template <class S>
Critic<S>::Critic(Critic&&) noexcept = default;
template <class S>
Critic<S>& Critic<S>::operator=(Critic&&) noexcept = default;

template <class S>
void Critic<S>::forward(const Batch<S>& batch, std::vector<S>& value) {
  batch.check("critic input");
  Cache& c = *cache_;
  const int E = cfg_.emb, I = cfg_.inner(), H = cfg_.heads, Dh = cfg_.head_dim;
  const int B = batch.B;
  c.B = B;
  c.N_max = batch.N_max;
  c.len = batch.lengths;
  c.off.assign(static_cast<std::size_t>(B) + 1, 0);
  c.att_off.assign(static_cast<std::size_t>(B) + 1, 0);
  for (std::size_t b = 0; b < static_cast<std::size_t>(B); ++b) {
    const auto n = static_cast<std::size_t>(c.len[b]);
    c.off[b + 1] = c.off[b] + static_cast<int>(n);
    c.att_off[b + 1] = c.att_off[b] + static_cast<std::size_t>(H) * n * (n + 1) / 2;
  }
  const int P = c.off[static_cast<std::size_t>(B)];
  c.P = P;
  c.X.resize(kOtherDim, P);
  for (int b = 0; b < B; ++b) {
    for (int i = 0; i < c.len[static_cast<std::size_t>(b)]; ++i) {
      const S* src = batch.other.data() + (static_cast<std::size_t>(b) * static_cast<std::size_t>(batch.N_max) +
                                           static_cast<std::size_t>(i)) *
                                              kOtherDim;
      for (int k = 0; k < kOtherDim; ++k) c.X(k, c.off[static_cast<std::size_t>(b)] + i) = src[k];
    }
  }
  c.Hst.resize(kHostDim, B);
  for (int b = 0; b < B; ++b) {
    for (int k = 0; k < kHostDim; ++k)
      c.Hst(k, b) = batch.host[static_cast<std::size_t>(b) * kHostDim + static_cast<std::size_t>(k)];
  }
  const S eps = static_cast<S>(cfg_.ln_eps);

  c.e.resize(E, P);
  detail::linear(ps_, c.embed, c.X, c.e);
  relu(c.e);
  ln_forward(ps_, c.ln1, eps, c.e, c.lc1, c.x1);
  c.kv_o.resize(2 * I, P);
  detail::linear(ps_, c.kv, c.x1, c.kv_o);
  c.q_o.resize(I, P);
  detail::linear(ps_, c.q, c.x1, c.q_o);

  // Causal softmax attention per sample and head.
  c.u.setZero(I, P);
  c.prob.assign(c.att_off[static_cast<std::size_t>(B)], S(0));
  const S scale = S(1) / std::sqrt(static_cast<S>(Dh));
  std::vector<S> sc;
  for (int b = 0; b < B; ++b) {
    const int n = c.len[static_cast<std::size_t>(b)], o = c.off[static_cast<std::size_t>(b)];
    const std::size_t tri = static_cast<std::size_t>(n) * static_cast<std::size_t>(n + 1) / 2;
    for (int h = 0; h < H; ++h) {
      for (int i = 0; i < n; ++i) {
        S* p = c.prob.data() + c.att_off[static_cast<std::size_t>(b)] + static_cast<std::size_t>(h) * tri +
               static_cast<std::size_t>(i) * static_cast<std::size_t>(i + 1) / 2;
        const auto qi = c.q_o.col(o + i).segment(h * Dh, Dh);
        S mx = -std::numeric_limits<S>::infinity();
        for (int j = 0; j <= i; ++j) {
          p[j] = scale * qi.dot(c.kv_o.col(o + j).segment(h * Dh, Dh));
          mx = std::max(mx, p[j]);
        }
        S sum = S(0);
        for (int j = 0; j <= i; ++j) {
          p[j] = std::exp(p[j] - mx);
          sum += p[j];
        }
        auto ui = c.u.col(o + i).segment(h * Dh, Dh);
        for (int j = 0; j <= i; ++j) {
          p[j] /= sum;
          ui += p[j] * c.kv_o.col(o + j).segment(I + h * Dh, Dh);
        }
      }
    }
  }
  c.a1.resize(E, P);
  detail::linear(ps_, c.proj, c.u, c.a1);
  relu(c.a1);
  dgate_forward(ps_, c.g1, c.e, c.a1, c.gc1);
  ln_forward(ps_, c.ln2, eps, c.gc1.o, c.lc2, c.l2);
  c.m1.resize(cfg_.mlp_hidden, P);
  detail::linear(ps_, c.mlp1, c.l2, c.m1);
  relu(c.m1);
  c.m.resize(E, P);
  detail::linear(ps_, c.mlp2, c.m1, c.m);
  relu(c.m);
  dgate_forward(ps_, c.g2, c.gc1.o, c.m, c.gc2);

  c.pooled.setZero(E, B);
  for (int b = 0; b < B; ++b) {
    const int n = c.len[static_cast<std::size_t>(b)];
    if (n > 0)
      c.pooled.col(b) =
          detail::row_sums(c.gc2.o.middleCols(c.off[static_cast<std::size_t>(b)], n)) * (S(1) / static_cast<S>(n));
  }
  c.v1.resize(cfg_.fc1, B);
  detail::linear(ps_, c.fc1, c.pooled, c.v1);
  relu(c.v1);
  c.cat.resize(kHostDim + cfg_.fc1, B);
  c.cat.topRows(kHostDim) = c.Hst;
  c.cat.bottomRows(cfg_.fc1) = c.v1;
  c.v2.resize(cfg_.fc2, B);
  detail::linear(ps_, c.fc2, c.cat, c.v2);
  relu(c.v2);
  Mat<S> v(1, B);
  detail::linear(ps_, c.out, c.v2, v);
  value.resize(static_cast<std::size_t>(B));
  for (int b = 0; b < B; ++b) value[static_cast<std::size_t>(b)] = v(0, b);
  c.valid = true;
}

template <class S>
void Critic<S>::backward(const std::vector<S>& dvalue, std::vector<S>* dhost, std::vector<S>* dother) {
  Cache& c = *cache_;
  if (!c.valid) throw Error("Critic::backward called without a forward pass");
  const int E = cfg_.emb, I = cfg_.inner(), H = cfg_.heads, Dh = cfg_.head_dim;
  const int B = c.B, P = c.P;
  if (dvalue.size() != static_cast<std::size_t>(B)) throw Error("Critic::backward: dvalue must have B values");
  using detail::W;
  Mat<S>& gv = c.gv;
  gv.resize(1, B);
  for (int b = 0; b < B; ++b) gv(0, b) = dvalue[static_cast<std::size_t>(b)];
  detail::linear_grad_params(ps_, c.out, c.v2, gv);
  Mat<S>& g2 = c.gfc2;
  g2.noalias() = W(ps_, c.out).transpose() * gv;
  relu_back(c.v2, g2);
  detail::linear_grad_params(ps_, c.fc2, c.cat, g2);
  Mat<S>& gcat = c.gcat;
  gcat.noalias() = W(ps_, c.fc2).transpose() * g2;
  Mat<S>& g1 = c.gfc1;
  g1 = gcat.bottomRows(cfg_.fc1);
  relu_back(c.v1, g1);
  detail::linear_grad_params(ps_, c.fc1, c.pooled, g1);
  Mat<S>& gpool = c.gpool;
  gpool.noalias() = W(ps_, c.fc1).transpose() * g1;
  Mat<S>& go2 = c.go2;
  go2.setZero(E, P);
  for (int b = 0; b < B; ++b) {
    const int n = c.len[static_cast<std::size_t>(b)];
    if (n == 0) continue;
    const S inv = S(1) / static_cast<S>(n);
    for (int i = 0; i < n; ++i) go2.col(c.off[static_cast<std::size_t>(b)] + i) = gpool.col(b) * inv;
  }
  Mat<S>& go1 = c.go1;
  Mat<S>& gm = c.gm;
  dgate_backward(ps_, c.g2, c.gc1.o, c.m, c.gc2, go2, go1, gm, c.gs);
  relu_back(c.m, gm);
  detail::linear_grad_params(ps_, c.mlp2, c.m1, gm);
  Mat<S>& gm1 = c.gm1;
  gm1.noalias() = W(ps_, c.mlp2).transpose() * gm;
  relu_back(c.m1, gm1);
  detail::linear_grad_params(ps_, c.mlp1, c.l2, gm1);
  Mat<S>& gl2 = c.gl2;
  gl2.noalias() = W(ps_, c.mlp1).transpose() * gm1;
  Mat<S>& tmp = c.tmp;
  ln_backward(ps_, c.ln2, c.lc2, gl2, tmp);
  go1 += tmp;
  Mat<S>& ge = c.ge;
  Mat<S>& ga1 = c.ga1;
  dgate_backward(ps_, c.g1, c.e, c.a1, c.gc1, go1, ge, ga1, c.gs);
  relu_back(c.a1, ga1);
  detail::linear_grad_params(ps_, c.proj, c.u, ga1);
  Mat<S>& gu = c.gu;
  gu.noalias() = W(ps_, c.proj).transpose() * ga1;

  Mat<S>& gkv = c.gkv;
  gkv.setZero(2 * I, P);
  Mat<S>& gq = c.gq;
  gq.setZero(I, P);
  const S scale = S(1) / std::sqrt(static_cast<S>(Dh));
  std::vector<S> gp;
  for (int b = 0; b < B; ++b) {
    const int n = c.len[static_cast<std::size_t>(b)], o = c.off[static_cast<std::size_t>(b)];
    const std::size_t tri = static_cast<std::size_t>(n) * static_cast<std::size_t>(n + 1) / 2;
    gp.resize(static_cast<std::size_t>(n));
    for (int h = 0; h < H; ++h) {
      for (int i = 0; i < n; ++i) {
        const S* p = c.prob.data() + c.att_off[static_cast<std::size_t>(b)] + static_cast<std::size_t>(h) * tri +
                     static_cast<std::size_t>(i) * static_cast<std::size_t>(i + 1) / 2;
        const auto gui = gu.col(o + i).segment(h * Dh, Dh);
        S dot = S(0);
        for (int j = 0; j <= i; ++j) {
          gp[static_cast<std::size_t>(j)] = gui.dot(c.kv_o.col(o + j).segment(I + h * Dh, Dh));
          dot += p[j] * gp[static_cast<std::size_t>(j)];
          gkv.col(o + j).segment(I + h * Dh, Dh) += p[j] * gui;
        }
        for (int j = 0; j <= i; ++j) {
          const S ds = scale * p[j] * (gp[static_cast<std::size_t>(j)] - dot);
          gq.col(o + i).segment(h * Dh, Dh) += ds * c.kv_o.col(o + j).segment(h * Dh, Dh);
          gkv.col(o + j).segment(h * Dh, Dh) += ds * c.q_o.col(o + i).segment(h * Dh, Dh);
        }
      }
    }
  }
  detail::linear_grad_params(ps_, c.kv, c.x1, gkv);
  detail::linear_grad_params(ps_, c.q, c.x1, gq);
  Mat<S>& gx1 = c.gx1;
  gx1.noalias() = W(ps_, c.kv).transpose() * gkv;
  gx1.noalias() += W(ps_, c.q).transpose() * gq;
  ln_backward(ps_, c.ln1, c.lc1, gx1, tmp);
  ge += tmp;
  relu_back(c.e, ge);
  detail::linear_grad_params(ps_, c.embed, c.X, ge);
  if (dhost != nullptr) {
    dhost->assign(static_cast<std::size_t>(B) * kHostDim, S(0));
    for (int b = 0; b < B; ++b) {
      for (int k = 0; k < kHostDim; ++k)
        (*dhost)[static_cast<std::size_t>(b) * kHostDim + static_cast<std::size_t>(k)] = gcat(k, b);
    }
  }
  if (dother != nullptr) {
    Mat<S>& gX = c.gX;
    gX.noalias() = W(ps_, c.embed).transpose() * ge;
    dother->assign(static_cast<std::size_t>(B) * static_cast<std::size_t>(c.N_max) * kOtherDim, S(0));
    for (int b = 0; b < B; ++b) {
      for (int i = 0; i < c.len[static_cast<std::size_t>(b)]; ++i) {
        S* dst =
            dother->data() +
            (static_cast<std::size_t>(b) * static_cast<std::size_t>(c.N_max) + static_cast<std::size_t>(i)) * kOtherDim;
        for (int k = 0; k < kOtherDim; ++k) dst[k] = gX(k, c.off[static_cast<std::size_t>(b)] + i);
      }
    }
  }
}

template class Critic<float>;
template class Critic<double>;

}  // namespace casrl::snn
