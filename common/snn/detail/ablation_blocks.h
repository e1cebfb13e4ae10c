#pragma once
// Internal to ablation_actors.cpp and lstm_critic.cpp: the building blocks of the encoder ablations (spec §6.7) and
// the LSTM critic (§6.6). Packing of variable-length batches (only valid rows are computed), Linear, LayerNorm, the
// gating unit (spiking or smooth), spiking and softmax causal attention, the SpikeGTr and GTr trunks, the LSTM layer
// (PyTorch cell or the stateless spiking cell), the spiking head "H" and the ReLU head.
// Every block caches what its backward needs; backward accumulates parameter gradients into the ParamSet.
// Matrices hold one column per position; spiking blocks hold T steps side by side (column t * n + p).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "snn/batch.h"
#include "snn/config.h"
#include "snn/detail/eigen_ops.h"
#include "snn/params.h"

namespace casrl::snn::blocks {

using detail::Lin;
using detail::Mat;
using detail::Spike;
using Idx = Eigen::Index;

inline std::size_t uz(int v) { return static_cast<std::size_t>(v); }

// The reference's padding row after input normalisation (spec §1.7). The LSTM networks read it when n = 0 (their
// readout index is clipped to 1, spec §6.6/§6.7.1), so the result never depends on the batch's padding values.
inline constexpr double kPaddingRow[kOtherDim] = {-2.0, -2.0, 0.0, 0.0, -0.5, 0.0, 9.0};

// Registers name.weight [out, in] (+ name.bias [out]) with init U(-bound, bound); bound <= 0 means 1/sqrt(in).
template <class S>
Lin add_linear(ParamSet<S>& ps, const std::string& name, int out, int in, bool bias = true, double bound = 0.0) {
  const double bd = bound > 0.0 ? bound : 1.0 / std::sqrt(static_cast<double>(in));
  Lin l;
  l.out = out;
  l.in = in;
  l.w = ps.add(name + ".weight", {out, in}, -bd, bd);
  if (bias) l.b = ps.add(name + ".bias", {out}, -bd, bd);
  return l;
}

template <class S>
void set_trainable(ParamSet<S>& ps, const Lin& l, bool on) {
  ps[uz(l.w)].trainable = on;
  if (l.b >= 0) ps[uz(l.b)].trainable = on;
}

// ---------------------------------------------------------------------------------------------------------------
// Packing

// Sample-major: position off[b] + i holds agent i < len[b] of sample b.
struct Layout {
  int B = 0, N_max = 0, P = 0;
  std::vector<int> len, off;  // off has B + 1 entries
  void build(const std::vector<int>& lengths, int n_max) {
    B = static_cast<int>(lengths.size());
    N_max = n_max;
    len = lengths;
    off.assign(uz(B) + 1, 0);
    for (std::size_t b = 0; b < uz(B); ++b) off[b + 1] = off[b] + len[b];
    P = off[uz(B)];
  }
  int col(int b, int i) const { return off[uz(b)] + i; }
  int rows(int b) const { return len[uz(b)]; }   // rows the network computes
  int real(int b) const { return len[uz(b)]; }   // rows taken from the batch
};

// Step-major for recurrences (PyTorch's packed sequence): samples sorted by length, longest first; step k holds the
// active[k] samples with len > k, as ranks 0..active[k]-1, at columns step_off[k] .. step_off[k] + active[k] - 1.
// The previous step of every active sample is then the first active[k] columns of step k - 1.
// len = max(n, 1): a sample without other agents runs one step on kPaddingRow.
struct SeqLayout {
  int B = 0, N_max = 0, P = 0, steps = 0;
  std::vector<int> n, len, rank, active, step_off;
  void build(const std::vector<int>& lengths, int n_max) {
    B = static_cast<int>(lengths.size());
    N_max = n_max;
    n = lengths;
    len.resize(uz(B));
    for (std::size_t b = 0; b < uz(B); ++b) len[b] = std::max(n[b], 1);
    std::vector<int> order(uz(B));
    for (int b = 0; b < B; ++b) order[uz(b)] = b;
    std::stable_sort(order.begin(), order.end(), [&](int a, int c) { return len[uz(a)] > len[uz(c)]; });
    rank.resize(uz(B));
    for (int r = 0; r < B; ++r) rank[uz(order[uz(r)])] = r;
    steps = B > 0 ? len[uz(order[0])] : 0;
    active.assign(uz(steps), 0);
    for (int b = 0; b < B; ++b) {
      for (int k = 0; k < len[uz(b)]; ++k) ++active[uz(k)];
    }
    step_off.assign(uz(steps) + 1, 0);
    for (std::size_t k = 0; k < uz(steps); ++k) step_off[k + 1] = step_off[k] + active[k];
    P = step_off[uz(steps)];
  }
  int col(int b, int k) const { return step_off[uz(k)] + rank[uz(b)]; }
  int last(int b) const { return col(b, len[uz(b)] - 1); }
  int rows(int b) const { return len[uz(b)]; }
  int real(int b) const { return n[uz(b)]; }
};

// [7 x P]: the valid rows; rows beyond real(b) (only the n = 0 step of SeqLayout) get kPaddingRow.
template <class S, class L>
Mat<S> pack_other(const Batch<S>& batch, const L& lay) {
  Mat<S> X(kOtherDim, lay.P);
  for (int b = 0; b < lay.B; ++b) {
    for (int i = 0; i < lay.rows(b); ++i) {
      const Idx c = lay.col(b, i);
      if (i < lay.real(b)) {
        const S* src = batch.other.data() + (uz(b) * uz(batch.N_max) + uz(i)) * kOtherDim;
        for (int k = 0; k < kOtherDim; ++k) X(k, c) = src[k];
      } else {
        for (int k = 0; k < kOtherDim; ++k) X(k, c) = static_cast<S>(kPaddingRow[k]);
      }
    }
  }
  return X;
}

template <class S>
Mat<S> pack_host(const Batch<S>& batch) {
  Mat<S> H(kHostDim, batch.B);
  for (int b = 0; b < batch.B; ++b) {
    for (int k = 0; k < kHostDim; ++k) H(k, b) = batch.host[uz(b) * kHostDim + uz(k)];
  }
  return H;
}

// Scatters the gradient of the packed rows into [B, N_max, 7]; padding (and the n = 0 padding row) gets 0.
template <class S, class L>
void unpack_other_grad(const L& lay, const Mat<S>& gX, std::vector<S>& dother) {
  dother.assign(uz(lay.B) * uz(lay.N_max) * kOtherDim, S(0));
  for (int b = 0; b < lay.B; ++b) {
    for (int i = 0; i < lay.real(b); ++i) {
      S* dst = dother.data() + (uz(b) * uz(lay.N_max) + uz(i)) * kOtherDim;
      for (int k = 0; k < kOtherDim; ++k) dst[k] = gX(k, lay.col(b, i));
    }
  }
}

template <class S>
void unpack_host_grad(const Mat<S>& gH, std::vector<S>& dhost) {
  dhost.assign(static_cast<std::size_t>(gH.cols()) * kHostDim, S(0));
  for (Idx b = 0; b < gH.cols(); ++b) {
    for (int k = 0; k < kHostDim; ++k) dhost[static_cast<std::size_t>(b) * kHostDim + uz(k)] = gH(k, b);
  }
}

// out[:, t*B + b] = scale[b] * sum_{i < len b} x[:, t*P + off b + i] for T steps.
template <class S>
void pool_rows(const Layout& lay, int T, const Mat<S>& x, const std::vector<S>& scale, Mat<S>& out) {
  out.setZero(x.rows(), static_cast<Idx>(T) * lay.B);
  for (int t = 0; t < T; ++t) {
    for (int b = 0; b < lay.B; ++b) {
      const int nb = lay.len[uz(b)];
      if (nb == 0) continue;
      out.col(static_cast<Idx>(t) * lay.B + b) =
          x.middleCols(static_cast<Idx>(t) * lay.P + lay.off[uz(b)], nb).rowwise().sum() * scale[uz(b)];
    }
  }
}

// Backward of pool_rows: every pooled row receives scale[b] times its sample's gradient.
template <class S>
void pool_rows_back(const Layout& lay, int T, const Mat<S>& g, const std::vector<S>& scale, Mat<S>& gx) {
  gx.resize(g.rows(), static_cast<Idx>(T) * lay.P);
  for (int t = 0; t < T; ++t) {
    for (int b = 0; b < lay.B; ++b) {
      const auto gb = (g.col(static_cast<Idx>(t) * lay.B + b) * scale[uz(b)]).eval();
      for (int i = 0; i < lay.len[uz(b)]; ++i) gx.col(static_cast<Idx>(t) * lay.P + lay.off[uz(b)] + i) = gb;
    }
  }
}

// Mean weights float(1/n) computed in double (spec §6.7: multiplied, never divided); an empty mean pools to 0
// (the reference divides by 0, defect 6.8 item 5; it never feeds n = 0).
template <class S>
std::vector<S> mean_scale(const std::vector<int>& len) {
  std::vector<S> s(len.size());
  for (std::size_t b = 0; b < len.size(); ++b) s[b] = len[b] > 0 ? static_cast<S>(1.0 / static_cast<double>(len[b])) : S(0);
  return s;
}

// ---------------------------------------------------------------------------------------------------------------
// Neurons and activations

// Reset neuron over T steps on [rows x T*cols] caches: v_t = lam v_{t-1} (1 - s_{t-1}) + c_t, s_t = fire(v_t).
// `cur` is either [rows x T*cols] (one current per step) or [rows x cols] (the same current at every step).
template <class S>
void neuron_forward(Spike k, S lam, int T, const Mat<S>& cur, Idx cols, Mat<S>& v, Mat<S>& s) {
  v.resize(cur.rows(), static_cast<Idx>(T) * cols);
  s.resize(cur.rows(), static_cast<Idx>(T) * cols);
  const std::size_t n = static_cast<std::size_t>(cur.rows()) * static_cast<std::size_t>(cols);
  const bool constant = cur.cols() == cols;
  for (int t = 0; t < T; ++t) {
    S* vt = v.data() + uz(t) * n;
    S* st = s.data() + uz(t) * n;
    const S* ct = cur.data() + (constant ? 0 : uz(t) * n);
    detail::neuron_step(k, lam, t == 0, t > 0 ? vt - n : nullptr, t > 0 ? st - n : nullptr, ct, vt, st, n);
  }
}

// Sum over the T column blocks of g [rows x T*cols]: the gradient of a current that is the same at every step.
template <class S>
Mat<S> sum_steps(const Mat<S>& g, int T, Idx cols) {
  Mat<S> out = Mat<S>::Zero(g.rows(), cols);
  for (int t = 0; t < T; ++t) out += g.middleCols(static_cast<Idx>(t) * cols, cols);
  return out;
}

template <class S>
S sigmoid(S v) {
  return S(1) / (S(1) + std::exp(-v));
}

// In place: g <- g * ReLU'(pre) given the ReLU output y (ReLU'(0) = 0, PyTorch).
template <class S>
void relu_back(const Mat<S>& y, Mat<S>& g) {
  g = (y.array() > S(0)).select(g, S(0));
}

// ---------------------------------------------------------------------------------------------------------------
// Gating unit (Eq. 10): r = a(Wr y + Ur x), z = a(Wz y + Uz x - bg), h = a_h(Wg y + Ug (r x)), o = (1 - z) x + z h.
// Spiking: a = a_h = Heaviside with the erf surrogate (README §3 G). Smooth: a = sigmoid, a_h = tanh (README §5).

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
struct Gate {
  GateIdx idx;
  bool spiking = true;
  Mat<S> rp, zp, hp, r, z, h, rx, o;

  S act(S v) const { return spiking ? detail::fire(Spike::G, v) : sigmoid(v); }
  S act_h(S v) const { return spiking ? detail::fire(Spike::G, v) : std::tanh(v); }
  // d a / d pre given pre and a.
  S dact(S pre, S a) const { return spiking ? detail::surrogate(Spike::G, pre) : a * (S(1) - a); }
  S dact_h(S pre, S a) const { return spiking ? detail::surrogate(Spike::G, pre) : S(1) - a * a; }

  void forward(const ParamSet<S>& ps, const Mat<S>& x, const Mat<S>& y) {
    using detail::W;
    rp.noalias() = W(ps, idx.Wr) * y;
    rp.noalias() += W(ps, idx.Ur) * x;
    zp.noalias() = W(ps, idx.Wz) * y;
    zp.noalias() += W(ps, idx.Uz) * x;
    zp.colwise() -= detail::bvec(ps, idx.bg, static_cast<int>(x.rows()));
    r = rp.unaryExpr([this](S v) { return act(v); });
    z = zp.unaryExpr([this](S v) { return act(v); });
    rx = r.cwiseProduct(x);
    hp.noalias() = W(ps, idx.Wg) * y;
    hp.noalias() += W(ps, idx.Ug) * rx;
    h = hp.unaryExpr([this](S v) { return act_h(v); });
    o = ((S(1) - z.array()) * x.array() + z.array() * h.array()).matrix();
  }

  // gx, gy are overwritten with dL/dx, dL/dy.
  void backward(ParamSet<S>& ps, const Mat<S>& x, const Mat<S>& y, const Mat<S>& go, Mat<S>& gx, Mat<S>& gy) const {
    using detail::gW;
    using detail::W;
    const Idx E = x.rows(), n = x.cols();
    Mat<S> gz(E, n), ghp(E, n);
    gx.resize(E, n);
    for (Idx j = 0; j < n; ++j) {
      for (Idx i = 0; i < E; ++i) {
        const S g = go(i, j);
        gz(i, j) = g * (h(i, j) - x(i, j)) * dact(zp(i, j), z(i, j));
        ghp(i, j) = g * z(i, j) * dact_h(hp(i, j), h(i, j));
        gx(i, j) = g * (S(1) - z(i, j));
      }
    }
    gW(ps, idx.Wg).noalias() += ghp * y.transpose();
    gW(ps, idx.Ug).noalias() += ghp * rx.transpose();
    gy.noalias() = W(ps, idx.Wg).transpose() * ghp;
    const Mat<S> grx = W(ps, idx.Ug).transpose() * ghp;
    Mat<S> grp(E, n);
    for (Idx j = 0; j < n; ++j) {
      for (Idx i = 0; i < E; ++i) {
        grp(i, j) = grx(i, j) * x(i, j) * dact(rp(i, j), r(i, j));
        gx(i, j) += grx(i, j) * r(i, j);
      }
    }
    gW(ps, idx.Wz).noalias() += gz * y.transpose();
    gW(ps, idx.Uz).noalias() += gz * x.transpose();
    detail::gvec(ps, idx.bg, static_cast<int>(E)).noalias() -= gz.rowwise().sum();
    gy.noalias() += W(ps, idx.Wz).transpose() * gz;
    gx.noalias() += W(ps, idx.Uz).transpose() * gz;
    gW(ps, idx.Wr).noalias() += grp * y.transpose();
    gW(ps, idx.Ur).noalias() += grp * x.transpose();
    gy.noalias() += W(ps, idx.Wr).transpose() * grp;
    gx.noalias() += W(ps, idx.Ur).transpose() * grp;
  }
};

// ---------------------------------------------------------------------------------------------------------------
// LayerNorm over the feature rows of each column (biased variance, affine).

template <class S>
struct LayerNorm {
  int w = -1, b = -1, E = 0;
  S eps = S(1e-5);
  Mat<S> xhat;
  std::vector<S> rstd;

  void add_params(ParamSet<S>& ps, const std::string& name, int width, double epsilon) {
    E = width;
    eps = static_cast<S>(epsilon);
    w = ps.add(name + ".weight", {E}, 1.0, 1.0);
    b = ps.add(name + ".bias", {E}, 0.0, 0.0);
  }

  void forward(const ParamSet<S>& ps, const Mat<S>& x, Mat<S>& y) {
    const Idx n = x.cols();
    xhat.resize(E, n);
    rstd.resize(static_cast<std::size_t>(n));
    y.resize(E, n);
    const auto gamma = detail::bvec(ps, w, E);
    const auto beta = detail::bvec(ps, b, E);
    for (Idx j = 0; j < n; ++j) {
      const S mu = x.col(j).mean();
      const S var = (x.col(j).array() - mu).square().mean();
      const S rs = S(1) / std::sqrt(var + eps);
      rstd[static_cast<std::size_t>(j)] = rs;
      xhat.col(j) = (x.col(j).array() - mu) * rs;
      y.col(j) = (xhat.col(j).array() * gamma.array() + beta.array()).matrix();
    }
  }

  // gx is overwritten.
  void backward(ParamSet<S>& ps, const Mat<S>& gy, Mat<S>& gx) const {
    const Idx n = gy.cols();
    const auto gamma = detail::bvec(ps, w, E);
    auto ggamma = detail::gvec(ps, w, E);
    auto gbeta = detail::gvec(ps, b, E);
    gx.resize(E, n);
    for (Idx j = 0; j < n; ++j) {
      ggamma.array() += gy.col(j).array() * xhat.col(j).array();
      gbeta += gy.col(j);
      const auto gxh = (gy.col(j).array() * gamma.array()).eval();
      const S mean_g = gxh.mean();
      const S mean_gx = (gxh * xhat.col(j).array()).mean();
      gx.col(j) = (rstd[static_cast<std::size_t>(j)] * (gxh - mean_g - xhat.col(j).array() * mean_gx)).matrix();
    }
  }
};

// ---------------------------------------------------------------------------------------------------------------
// Causal attention over a sample-major Layout. Q is [I x P], K|V is [2I x P] (keys rows 0..I-1, values I..2I-1),
// head h uses rows h*Dh .. h*Dh + Dh - 1. Each (sample, head) block is an n x n matrix indexed (query i, key j);
// entries with j > i are masked: never computed as active, zero gradient.

// Softmax attention (README §5): u_i = sum_{j <= i} softmax_j(Q_i . K_j / sqrt(Dh)) V_j.
template <class S>
struct SoftmaxAttention {
  int H = 0, Dh = 0;
  std::vector<Mat<S>> prob;  // per (sample, head)

  void forward(const Layout& lay, const Mat<S>& q, const Mat<S>& kv, Mat<S>& u) {
    const int I = H * Dh;
    const S scale = static_cast<S>(1.0 / std::sqrt(static_cast<double>(Dh)));
    u.setZero(I, lay.P);
    prob.assign(uz(lay.B) * uz(H), Mat<S>());
    for (int b = 0; b < lay.B; ++b) {
      const int n = lay.len[uz(b)], o = lay.off[uz(b)];
      if (n == 0) continue;
      for (int h = 0; h < H; ++h) {
        Mat<S>& p = prob[uz(b) * uz(H) + uz(h)];
        p.noalias() = scale * (q.block(h * Dh, o, Dh, n).transpose() * kv.block(h * Dh, o, Dh, n));
        for (int i = 0; i < n; ++i) {
          const S mx = p.row(i).head(i + 1).maxCoeff();
          S sum = S(0);
          for (int j = 0; j <= i; ++j) {
            p(i, j) = std::exp(p(i, j) - mx);
            sum += p(i, j);
          }
          const S inv = S(1) / sum;
          for (int j = 0; j <= i; ++j) p(i, j) *= inv;
          for (int j = i + 1; j < n; ++j) p(i, j) = S(0);
        }
        u.block(h * Dh, o, Dh, n).noalias() = kv.block(I + h * Dh, o, Dh, n) * p.transpose();
      }
    }
  }

  // gq, gkv are overwritten.
  void backward(const Layout& lay, const Mat<S>& q, const Mat<S>& kv, const Mat<S>& gu, Mat<S>& gq, Mat<S>& gkv) const {
    const int I = H * Dh;
    const S scale = static_cast<S>(1.0 / std::sqrt(static_cast<double>(Dh)));
    gq.setZero(I, lay.P);
    gkv.setZero(2 * I, lay.P);
    for (int b = 0; b < lay.B; ++b) {
      const int n = lay.len[uz(b)], o = lay.off[uz(b)];
      if (n == 0) continue;
      for (int h = 0; h < H; ++h) {
        const Mat<S>& p = prob[uz(b) * uz(H) + uz(h)];
        const auto gU = gu.block(h * Dh, o, Dh, n);
        gkv.block(I + h * Dh, o, Dh, n).noalias() += gU * p;
        const Mat<S> gp = gU.transpose() * kv.block(I + h * Dh, o, Dh, n);  // (i, j)
        // softmax backward per row; masked p = 0 gives 0.
        const auto rowdot = (p.array() * gp.array()).rowwise().sum().eval();
        const Mat<S> gs = (p.array() * (gp.array().colwise() - rowdot)).matrix() * scale;
        gq.block(h * Dh, o, Dh, n).noalias() += kv.block(h * Dh, o, Dh, n) * gs.transpose();
        gkv.block(h * Dh, o, Dh, n).noalias() += q.block(h * Dh, o, Dh, n) * gs;
      }
    }
  }
};

// Spiking self-attention map (README §4): one IF neuron (sigmoid surrogate, fires on v >= 0, no leak) per
// (head, i, j <= i) fed Q_i . K_j / sqrt(Dh) at every step; u_i = float(1/(i+1)) * sum_{j <= i} s_ij V_j.
// q_s, kv_s, u are [.. x T*P].
template <class S>
struct SpikingAttention {
  int H = 0, Dh = 0, T = 1;
  std::vector<std::size_t> boff;  // per sample offset of its H n x n blocks within one step
  std::size_t per_step = 0;
  std::vector<S> v, s;            // T * per_step, blocks column-major (i + j n)

  using MapM = Eigen::Map<Mat<S>>;
  using CMapM = Eigen::Map<const Mat<S>>;

  void forward(const Layout& lay, int steps, const Mat<S>& q, const Mat<S>& kv, Mat<S>& u) {
    T = steps;
    const int I = H * Dh, P = lay.P;
    const S scale = static_cast<S>(1.0 / std::sqrt(static_cast<double>(Dh)));
    boff.assign(uz(lay.B) + 1, 0);
    for (std::size_t b = 0; b < uz(lay.B); ++b) boff[b + 1] = boff[b] + uz(H) * uz(lay.len[b]) * uz(lay.len[b]);
    per_step = boff[uz(lay.B)];
    v.assign(uz(T) * per_step, S(0));
    s.assign(uz(T) * per_step, S(0));
    u.setZero(I, static_cast<Idx>(T) * P);
    Mat<S> sc;
    for (int t = 0; t < T; ++t) {
      const Idx c0 = static_cast<Idx>(t) * P;
      for (int b = 0; b < lay.B; ++b) {
        const int n = lay.len[uz(b)];
        const Idx o = c0 + lay.off[uz(b)];
        for (int h = 0; h < H; ++h) {
          const std::size_t base = boff[uz(b)] + uz(h) * uz(n) * uz(n);
          MapM vt(v.data() + uz(t) * per_step + base, n, n), st(s.data() + uz(t) * per_step + base, n, n);
          sc.noalias() = scale * (q.block(h * Dh, o, Dh, n).transpose() * kv.block(h * Dh, o, Dh, n));
          for (int j = 0; j < n; ++j) {
            for (int i = j; i < n; ++i) {
              S vv = sc(i, j);
              if (t > 0) {
                const std::size_t prev = uz(t - 1) * per_step + base + uz(i) + uz(j) * uz(n);
                vv += v[prev] * (S(1) - s[prev]);
              }
              vt(i, j) = vv;
              st(i, j) = detail::fire(Spike::S, vv);
            }
          }
          auto ub = u.block(h * Dh, o, Dh, n);
          ub.noalias() = kv.block(I + h * Dh, o, Dh, n) * st.transpose();
          for (int i = 0; i < n; ++i) ub.col(i) *= static_cast<S>(1.0 / static_cast<double>(i + 1));
        }
      }
    }
  }

  // gq, gkv ([.. x T*P]) are overwritten.
  void backward(const Layout& lay, const Mat<S>& q, const Mat<S>& kv, const Mat<S>& gu, Mat<S>& gq, Mat<S>& gkv) const {
    const int I = H * Dh, P = lay.P;
    const S scale = static_cast<S>(1.0 / std::sqrt(static_cast<double>(Dh)));
    gq.setZero(I, static_cast<Idx>(T) * P);
    gkv.setZero(2 * I, static_cast<Idx>(T) * P);
    std::vector<S> g(uz(T) * per_step, S(0));  // dL/d s, then dL/d (input current) after the BPTT
    Mat<S> gus;
    for (int t = 0; t < T; ++t) {
      const Idx c0 = static_cast<Idx>(t) * P;
      for (int b = 0; b < lay.B; ++b) {
        const int n = lay.len[uz(b)];
        const Idx o = c0 + lay.off[uz(b)];
        for (int h = 0; h < H; ++h) {
          const std::size_t base = uz(t) * per_step + boff[uz(b)] + uz(h) * uz(n) * uz(n);
          CMapM st(s.data() + base, n, n);
          MapM gt(g.data() + base, n, n);
          gus = gu.block(h * Dh, o, Dh, n);
          for (int i = 0; i < n; ++i) gus.col(i) *= static_cast<S>(1.0 / static_cast<double>(i + 1));
          gkv.block(I + h * Dh, o, Dh, n).noalias() += gus * st;
          gt.noalias() = gus.transpose() * kv.block(I + h * Dh, o, Dh, n);
          gt.template triangularView<Eigen::StrictlyUpper>().setZero();  // masked pairs
        }
      }
    }
    detail::neuron_backward(Spike::S, S(1), T, per_step, v.data(), s.data(), g.data());
    for (int t = 0; t < T; ++t) {
      const Idx c0 = static_cast<Idx>(t) * P;
      for (int b = 0; b < lay.B; ++b) {
        const int n = lay.len[uz(b)];
        const Idx o = c0 + lay.off[uz(b)];
        for (int h = 0; h < H; ++h) {
          const std::size_t base = uz(t) * per_step + boff[uz(b)] + uz(h) * uz(n) * uz(n);
          const CMapM gt(g.data() + base, n, n);
          gq.block(h * Dh, o, Dh, n).noalias() += scale * (kv.block(h * Dh, o, Dh, n) * gt.transpose());
          gkv.block(h * Dh, o, Dh, n).noalias() += scale * (q.block(h * Dh, o, Dh, n) * gt);
        }
      }
    }
  }
};

// ---------------------------------------------------------------------------------------------------------------
// SpikeGTr trunk (spec §6.2 steps 1-6, README §4): embedding IF (R) -> K|V and Q IF (S) -> spiking attention ->
// projection -> a1 IF (R) -> spiking gate 1 (x = embedding spikes) -> SpikeMLP (two IF R) -> spiking gate 2.
// All neurons of the trunk have no leak. Output o2 [E x T*P], 0/1.

struct SpikeTrunkConfig {
  int emb = 512, heads = 8, head_dim = 128, mlp_hidden = 512;
  double gate_bias = 2.0;
  bool freeze_spike_mlp = false;
};

template <class S>
struct SpikeGtrTrunk {
  SpikeTrunkConfig cfg;
  Lin embed, kv, q, proj, mlp1, mlp2;
  Gate<S> g1, g2;
  SpikingAttention<S> att;
  int T = 1;
  Idx P = 0;
  Mat<S> X, ce, e_v, e_s, kv_v, kv_s, q_v, q_s, u, a1_v, a1_s, m1_v, m1_s, m2_v, m2_s;

  void add_params(ParamSet<S>& ps, const std::string& prefix, const SpikeTrunkConfig& c) {
    cfg = c;
    const int E = c.emb, I = c.heads * c.head_dim, M = c.mlp_hidden;
    embed = add_linear(ps, prefix + ".embed", E, kOtherDim);
    kv = add_linear(ps, prefix + ".kv", 2 * I, E);
    q = add_linear(ps, prefix + ".q", I, E);
    proj = add_linear(ps, prefix + ".proj", E, I);
    g1.idx = add_gate(ps, prefix + ".gate1", E, c.gate_bias);
    mlp1 = add_linear(ps, prefix + ".mlp1", M, E);
    mlp2 = add_linear(ps, prefix + ".mlp2", E, M);
    g2.idx = add_gate(ps, prefix + ".gate2", E, c.gate_bias);
    if (c.freeze_spike_mlp) {
      set_trainable(ps, mlp1, false);
      set_trainable(ps, mlp2, false);
    }
    g1.spiking = g2.spiking = true;
    att.H = c.heads;
    att.Dh = c.head_dim;
  }

  // X [7 x P] (sample-major valid rows); returns o2.
  const Mat<S>& forward(const ParamSet<S>& ps, const Layout& lay, int steps, Mat<S> x) {
    T = steps;
    P = lay.P;
    X = std::move(x);
    const S one(1);
    ce.resize(cfg.emb, P);
    detail::linear(ps, embed, X, ce);
    neuron_forward(Spike::R, one, T, ce, P, e_v, e_s);
    Mat<S> cur(kv.out, static_cast<Idx>(T) * P);
    detail::linear(ps, kv, e_s, cur);
    neuron_forward(Spike::S, one, T, cur, P, kv_v, kv_s);
    cur.resize(q.out, static_cast<Idx>(T) * P);
    detail::linear(ps, q, e_s, cur);
    neuron_forward(Spike::S, one, T, cur, P, q_v, q_s);
    att.forward(lay, T, q_s, kv_s, u);
    cur.resize(proj.out, static_cast<Idx>(T) * P);
    detail::linear(ps, proj, u, cur);
    neuron_forward(Spike::R, one, T, cur, P, a1_v, a1_s);
    g1.forward(ps, e_s, a1_s);
    cur.resize(mlp1.out, static_cast<Idx>(T) * P);
    detail::linear(ps, mlp1, g1.o, cur);
    neuron_forward(Spike::R, one, T, cur, P, m1_v, m1_s);
    cur.resize(mlp2.out, static_cast<Idx>(T) * P);
    detail::linear(ps, mlp2, m1_s, cur);
    neuron_forward(Spike::R, one, T, cur, P, m2_v, m2_s);
    g2.forward(ps, g1.o, m2_s);
    return g2.o;
  }

  // go2 [E x T*P] -> parameter gradients; gX [7 x P] overwritten.
  void backward(ParamSet<S>& ps, const Layout& lay, const Mat<S>& go2, Mat<S>& gX) {
    using detail::W;
    const S one(1);
    Mat<S> go1, gm2;
    g2.backward(ps, g1.o, m2_s, go2, go1, gm2);
    detail::neuron_backward(Spike::R, one, T, m2_v, m2_s, gm2);
    detail::linear_grad_params(ps, mlp2, m1_s, gm2);
    Mat<S> gm1 = W(ps, mlp2).transpose() * gm2;
    detail::neuron_backward(Spike::R, one, T, m1_v, m1_s, gm1);
    detail::linear_grad_params(ps, mlp1, g1.o, gm1);
    go1.noalias() += W(ps, mlp1).transpose() * gm1;
    Mat<S> ges, ga1;
    g1.backward(ps, e_s, a1_s, go1, ges, ga1);
    detail::neuron_backward(Spike::R, one, T, a1_v, a1_s, ga1);
    detail::linear_grad_params(ps, proj, u, ga1);
    const Mat<S> gu = W(ps, proj).transpose() * ga1;
    Mat<S> gq, gkv;
    att.backward(lay, q_s, kv_s, gu, gq, gkv);
    detail::neuron_backward(Spike::S, one, T, kv_v, kv_s, gkv);
    detail::linear_grad_params(ps, kv, e_s, gkv);
    ges.noalias() += W(ps, kv).transpose() * gkv;
    detail::neuron_backward(Spike::S, one, T, q_v, q_s, gq);
    detail::linear_grad_params(ps, q, e_s, gq);
    ges.noalias() += W(ps, q).transpose() * gq;
    detail::neuron_backward(Spike::R, one, T, e_v, e_s, ges);
    const Mat<S> gce = sum_steps(ges, T, P);
    detail::linear_grad_params(ps, embed, X, gce);
    gX.noalias() = W(ps, embed).transpose() * gce;
  }
};

// ---------------------------------------------------------------------------------------------------------------
// GTr trunk, a DNN (spec §6.7.4, README §5): ReLU embedding -> LN1 -> causal softmax attention -> projection, ReLU ->
// gate 1 (x = embedding before LN) -> LN2 -> MLP (ReLU after both layers) -> gate 2. Output o2 [E x P].

struct GtrTrunkConfig {
  int emb = 256, heads = 8, head_dim = 128, mlp_hidden = 256;
  double gate_bias = 2.0, ln_eps = 1e-5;
};

template <class S>
struct GtrTrunk {
  GtrTrunkConfig cfg;
  Lin embed, kv, q, proj, mlp1, mlp2;
  LayerNorm<S> ln1, ln2;
  Gate<S> g1, g2;
  SoftmaxAttention<S> att;
  Mat<S> X, e, x1, kvo, qo, u, a1, l2, m1, m;

  void add_params(ParamSet<S>& ps, const std::string& prefix, const GtrTrunkConfig& c) {
    cfg = c;
    const int E = c.emb, I = c.heads * c.head_dim, M = c.mlp_hidden;
    embed = add_linear(ps, prefix + ".embed", E, kOtherDim);
    ln1.add_params(ps, prefix + ".ln1", E, c.ln_eps);
    kv = add_linear(ps, prefix + ".kv", 2 * I, E);
    q = add_linear(ps, prefix + ".q", I, E);
    proj = add_linear(ps, prefix + ".proj", E, I);
    g1.idx = add_gate(ps, prefix + ".gate1", E, c.gate_bias);
    ln2.add_params(ps, prefix + ".ln2", E, c.ln_eps);
    mlp1 = add_linear(ps, prefix + ".mlp1", M, E);
    mlp2 = add_linear(ps, prefix + ".mlp2", E, M);
    g2.idx = add_gate(ps, prefix + ".gate2", E, c.gate_bias);
    g1.spiking = g2.spiking = false;
    att.H = c.heads;
    att.Dh = c.head_dim;
  }

  const Mat<S>& forward(const ParamSet<S>& ps, const Layout& lay, Mat<S> x) {
    X = std::move(x);
    const Idx P = lay.P;
    e.resize(cfg.emb, P);
    detail::linear(ps, embed, X, e);
    e = e.cwiseMax(S(0));
    ln1.forward(ps, e, x1);
    kvo.resize(kv.out, P);
    detail::linear(ps, kv, x1, kvo);
    qo.resize(q.out, P);
    detail::linear(ps, q, x1, qo);
    att.forward(lay, qo, kvo, u);
    a1.resize(proj.out, P);
    detail::linear(ps, proj, u, a1);
    a1 = a1.cwiseMax(S(0));
    g1.forward(ps, e, a1);
    ln2.forward(ps, g1.o, l2);
    m1.resize(mlp1.out, P);
    detail::linear(ps, mlp1, l2, m1);
    m1 = m1.cwiseMax(S(0));
    m.resize(mlp2.out, P);
    detail::linear(ps, mlp2, m1, m);
    m = m.cwiseMax(S(0));
    g2.forward(ps, g1.o, m);
    return g2.o;
  }

  void backward(ParamSet<S>& ps, const Layout& lay, const Mat<S>& go2, Mat<S>& gX) {
    using detail::W;
    Mat<S> go1, gm;
    g2.backward(ps, g1.o, m, go2, go1, gm);
    relu_back(m, gm);
    detail::linear_grad_params(ps, mlp2, m1, gm);
    Mat<S> gm1 = W(ps, mlp2).transpose() * gm;
    relu_back(m1, gm1);
    detail::linear_grad_params(ps, mlp1, l2, gm1);
    const Mat<S> gl2 = W(ps, mlp1).transpose() * gm1;
    Mat<S> tmp;
    ln2.backward(ps, gl2, tmp);
    go1 += tmp;
    Mat<S> ge, ga1;
    g1.backward(ps, e, a1, go1, ge, ga1);
    relu_back(a1, ga1);
    detail::linear_grad_params(ps, proj, u, ga1);
    const Mat<S> gu = W(ps, proj).transpose() * ga1;
    Mat<S> gq, gkv;
    att.backward(lay, qo, kvo, gu, gq, gkv);
    detail::linear_grad_params(ps, kv, x1, gkv);
    detail::linear_grad_params(ps, q, x1, gq);
    Mat<S> gx1 = W(ps, kv).transpose() * gkv;
    gx1.noalias() += W(ps, q).transpose() * gq;
    ln1.backward(ps, gx1, tmp);
    ge += tmp;
    relu_back(e, ge);
    detail::linear_grad_params(ps, embed, X, ge);
    gX.noalias() = W(ps, embed).transpose() * ge;
  }
};

// ---------------------------------------------------------------------------------------------------------------
// One-layer LSTM over a SeqLayout from the zero state, gate rows i, f, g, o (PyTorch order), two bias vectors.
// Smooth (PyTorch cell): i, f, o = sigmoid, g = tanh, h = o tanh(c).
// Spiking (spec §6.7.1): i, f, g, o = Heaviside(u >= 0) with the erf surrogate, h = o c (no tanh; c, h are counts).
// c = f c_prev + i g in both.

template <class S>
struct LstmLayer {
  Lin ih, hh;
  int Hd = 0;
  bool spiking = false;
  Mat<S> X, U, G, C, Hh, Cprev, Hprev, TC;  // U pre-activations, G gate values [4H x P]; TC = tanh(C) (smooth)

  void add_params(ParamSet<S>& ps, const std::string& prefix, int in, int hidden) {
    Hd = hidden;
    const double bd = 1.0 / std::sqrt(static_cast<double>(hidden));
    ih.out = hh.out = 4 * hidden;
    ih.in = in;
    hh.in = hidden;
    ih.w = ps.add(prefix + ".weight_ih", {4 * hidden, in}, -bd, bd);
    hh.w = ps.add(prefix + ".weight_hh", {4 * hidden, hidden}, -bd, bd);
    ih.b = ps.add(prefix + ".bias_ih", {4 * hidden}, -bd, bd);
    hh.b = ps.add(prefix + ".bias_hh", {4 * hidden}, -bd, bd);
  }

  S gate(S u) const { return spiking ? detail::fire(Spike::G, u) : sigmoid(u); }
  S gate_g(S u) const { return spiking ? detail::fire(Spike::G, u) : std::tanh(u); }
  S dgate(S u, S a) const { return spiking ? detail::surrogate(Spike::G, u) : a * (S(1) - a); }
  S dgate_g(S u, S a) const { return spiking ? detail::surrogate(Spike::G, u) : S(1) - a * a; }

  // X [in x P] in SeqLayout order; outputs h in Hh [H x P].
  void forward(const ParamSet<S>& ps, const SeqLayout& seq, Mat<S> x) {
    using detail::W;
    X = std::move(x);
    const Idx P = seq.P, H4 = 4 * Hd;
    U.resize(H4, P);
    detail::linear(ps, ih, X, U);
    U.colwise() += detail::bvec(ps, hh.b, 4 * Hd);
    G.resize(H4, P);
    for (Mat<S>* m : {&C, &Hh, &Cprev, &Hprev, &TC}) m->setZero(Hd, P);
    for (int k = 0; k < seq.steps; ++k) {
      const Idx c0 = seq.step_off[uz(k)], m = seq.active[uz(k)];
      if (k > 0) {
        const Idx p0 = seq.step_off[uz(k - 1)];
        Hprev.middleCols(c0, m) = Hh.middleCols(p0, m);
        Cprev.middleCols(c0, m) = C.middleCols(p0, m);
        U.middleCols(c0, m).noalias() += W(ps, hh) * Hprev.middleCols(c0, m);
      }
      for (Idx j = c0; j < c0 + m; ++j) {
        for (Idx r = 0; r < Hd; ++r) {
          const S gi = gate(U(r, j)), gf = gate(U(Hd + r, j)), gg = gate_g(U(2 * Hd + r, j)), go = gate(U(3 * Hd + r, j));
          G(r, j) = gi;
          G(Hd + r, j) = gf;
          G(2 * Hd + r, j) = gg;
          G(3 * Hd + r, j) = go;
          const S c = gf * Cprev(r, j) + gi * gg;
          C(r, j) = c;
          if (spiking) {
            Hh(r, j) = go * c;
          } else {
            TC(r, j) = std::tanh(c);
            Hh(r, j) = go * TC(r, j);
          }
        }
      }
    }
  }

  // gH [H x P]: dL/dh at every position from the readout; gX [in x P] overwritten.
  void backward(ParamSet<S>& ps, const SeqLayout& seq, Mat<S> gH, Mat<S>& gX) {
    using detail::W;
    const Idx P = seq.P;
    Mat<S> dU(4 * Hd, P);
    Mat<S> gC = Mat<S>::Zero(Hd, P);
    Mat<S> dcprev;
    for (int k = seq.steps - 1; k >= 0; --k) {
      const Idx c0 = seq.step_off[uz(k)], m = seq.active[uz(k)];
      dcprev.resize(Hd, m);
      for (Idx j = c0; j < c0 + m; ++j) {
        for (Idx r = 0; r < Hd; ++r) {
          const S dh = gH(r, j);
          const S gi = G(r, j), gf = G(Hd + r, j), gg = G(2 * Hd + r, j), go = G(3 * Hd + r, j);
          S dgo, dc;
          if (spiking) {
            dgo = dh * C(r, j);
            dc = gC(r, j) + dh * go;
          } else {
            const S tc = TC(r, j);
            dgo = dh * tc;
            dc = gC(r, j) + dh * go * (S(1) - tc * tc);
          }
          dU(r, j) = dc * gg * dgate(U(r, j), gi);
          dU(Hd + r, j) = dc * Cprev(r, j) * dgate(U(Hd + r, j), gf);
          dU(2 * Hd + r, j) = dc * gi * dgate_g(U(2 * Hd + r, j), gg);
          dU(3 * Hd + r, j) = dgo * dgate(U(3 * Hd + r, j), go);
          dcprev(r, j - c0) = dc * gf;
        }
      }
      if (k > 0) {
        const Idx p0 = seq.step_off[uz(k - 1)];
        gC.middleCols(p0, m) += dcprev;
        gH.middleCols(p0, m).noalias() += W(ps, hh).transpose() * dU.middleCols(c0, m);
      }
    }
    detail::linear_grad_params(ps, ih, X, dU);
    detail::gW(ps, hh).noalias() += dU * Hprev.transpose();
    detail::gvec(ps, hh.b, 4 * Hd).noalias() += dU.rowwise().sum();
    gX.noalias() = W(ps, ih).transpose() * dU;
  }
};

// ---------------------------------------------------------------------------------------------------------------
// Spiking head "H" (spec §6.7 common part): fc1 LIF (R, leak 0.5) fed the per-step current `cur` [A x T*B] (or a
// constant [A x B]), host LIF on Linear(4 -> O)(h), fc2 LIF on Linear(O + A -> F)([host spikes ; fc1 spikes]),
// leaky non-spiking output v <- 0.5 v + Linear(F -> K)(fc2 spikes). Logits = output membrane after step T.

template <class S>
struct SpikeHead {
  Lin host, fc2, out;
  int T = 1, A = 0, O = 0, F = 0, K = 0;
  Idx B = 0;
  Mat<S> Hst, ch, a_v, a_s, h_v, h_s, f_in, f_v, f_s, out_v;

  // Registers host, fc2, out (fc1 belongs to the encoder's pooling and is registered by the actor, before these).
  void add_params(ParamSet<S>& ps, const std::string& prefix, int fc1_width, int host_width, int fc2_width, int n_out) {
    A = fc1_width;
    O = host_width;
    F = fc2_width;
    K = n_out;
    host = add_linear(ps, prefix + ".host", O, kHostDim);
    fc2 = add_linear(ps, prefix + ".fc2", F, O + A);
    out = add_linear(ps, prefix + ".out", K, F);
  }

  void forward(const ParamSet<S>& ps, int steps, Mat<S> hst, const Mat<S>& cur, std::vector<S>& logits) {
    T = steps;
    Hst = std::move(hst);
    B = Hst.cols();
    const S half(0.5);
    neuron_forward(Spike::R, half, T, cur, B, a_v, a_s);
    ch.resize(O, B);
    detail::linear(ps, host, Hst, ch);
    neuron_forward(Spike::R, half, T, ch, B, h_v, h_s);
    f_in.resize(O + A, static_cast<Idx>(T) * B);
    f_in.topRows(O) = h_s;
    f_in.bottomRows(A) = a_s;
    Mat<S> fc(F, static_cast<Idx>(T) * B);
    detail::linear(ps, fc2, f_in, fc);
    neuron_forward(Spike::R, half, T, fc, B, f_v, f_s);
    out_v.resize(K, static_cast<Idx>(T) * B);
    detail::linear(ps, out, f_s, out_v);
    for (int t = 1; t < T; ++t) out_v.middleCols(static_cast<Idx>(t) * B, B) += half * out_v.middleCols(static_cast<Idx>(t - 1) * B, B);
    logits.resize(static_cast<std::size_t>(B) * uz(K));
    const Idx last = static_cast<Idx>(T - 1) * B;
    for (Idx b = 0; b < B; ++b) {
      for (int k = 0; k < K; ++k) logits[static_cast<std::size_t>(b) * uz(K) + uz(k)] = out_v(k, last + b);
    }
  }

  // gcur [A x T*B] = dL/d(fc1 current at each step); gHst [4 x B] (optional) = dL/dh. Both overwritten.
  void backward(ParamSet<S>& ps, const std::vector<S>& dlogits, Mat<S>& gcur, Mat<S>* gHst) {
    using detail::W;
    const S half(0.5);
    // out_v_T = sum_t 0.5^(T-1-t) I_t.
    Mat<S> gI(K, static_cast<Idx>(T) * B);
    const Idx last = static_cast<Idx>(T - 1) * B;
    for (Idx b = 0; b < B; ++b) {
      for (int k = 0; k < K; ++k) gI(k, last + b) = dlogits[static_cast<std::size_t>(b) * uz(K) + uz(k)];
    }
    for (int t = T - 2; t >= 0; --t) gI.middleCols(static_cast<Idx>(t) * B, B) = half * gI.middleCols(static_cast<Idx>(t + 1) * B, B);
    detail::linear_grad_params(ps, out, f_s, gI);
    Mat<S> gf = W(ps, out).transpose() * gI;
    detail::neuron_backward(Spike::R, half, T, f_v, f_s, gf);
    detail::linear_grad_params(ps, fc2, f_in, gf);
    const Mat<S> gin = W(ps, fc2).transpose() * gf;
    Mat<S> gh = gin.topRows(O);
    gcur = gin.bottomRows(A);
    detail::neuron_backward(Spike::R, half, T, a_v, a_s, gcur);
    detail::neuron_backward(Spike::R, half, T, h_v, h_s, gh);
    const Mat<S> gch = sum_steps(gh, T, B);
    detail::linear_grad_params(ps, host, Hst, gch);
    if (gHst != nullptr) gHst->noalias() = W(ps, host).transpose() * gch;
  }
};

// ---------------------------------------------------------------------------------------------------------------
// ReLU head of the DNN networks (spec §6.6, §6.7.4): v1 = ReLU(fc1 x), v2 = ReLU(fc2 [h ; v1]) (raw host first),
// y = out v2 [K x B].

template <class S>
struct ReluHead {
  Lin fc1, fc2, out;
  Mat<S> Hst, x, v1, cat, v2;

  void add_params(ParamSet<S>& ps, const std::string& prefix, int in, int c1, int c2, int k) {
    fc1 = add_linear(ps, prefix + ".fc1", c1, in);
    fc2 = add_linear(ps, prefix + ".fc2", c2, kHostDim + c1);
    out = add_linear(ps, prefix + ".out", k, c2);
  }

  // y [B, K] row-major.
  void forward(const ParamSet<S>& ps, Mat<S> hst, Mat<S> input, std::vector<S>& y) {
    Hst = std::move(hst);
    x = std::move(input);
    const Idx B = x.cols();
    v1.resize(fc1.out, B);
    detail::linear(ps, fc1, x, v1);
    v1 = v1.cwiseMax(S(0));
    cat.resize(kHostDim + fc1.out, B);
    cat.topRows(kHostDim) = Hst;
    cat.bottomRows(fc1.out) = v1;
    v2.resize(fc2.out, B);
    detail::linear(ps, fc2, cat, v2);
    v2 = v2.cwiseMax(S(0));
    Mat<S> o(out.out, B);
    detail::linear(ps, out, v2, o);
    y.resize(static_cast<std::size_t>(B) * uz(out.out));
    for (Idx b = 0; b < B; ++b) {
      for (int k = 0; k < out.out; ++k) y[static_cast<std::size_t>(b) * uz(out.out) + uz(k)] = o(k, b);
    }
  }

  // gx [in x B] and gHst [4 x B] (optional) overwritten.
  void backward(ParamSet<S>& ps, const std::vector<S>& dy, Mat<S>& gx, Mat<S>* gHst) {
    using detail::W;
    const Idx B = x.cols();
    Mat<S> go(out.out, B);
    for (Idx b = 0; b < B; ++b) {
      for (int k = 0; k < out.out; ++k) go(k, b) = dy[static_cast<std::size_t>(b) * uz(out.out) + uz(k)];
    }
    detail::linear_grad_params(ps, out, v2, go);
    Mat<S> g2 = W(ps, out).transpose() * go;
    relu_back(v2, g2);
    detail::linear_grad_params(ps, fc2, cat, g2);
    const Mat<S> gcat = W(ps, fc2).transpose() * g2;
    Mat<S> g1 = gcat.bottomRows(fc1.out);
    relu_back(v1, g1);
    detail::linear_grad_params(ps, fc1, x, g1);
    gx.noalias() = W(ps, fc1).transpose() * g1;
    if (gHst != nullptr) *gHst = gcat.topRows(kHostDim);
  }
};

}  // namespace casrl::snn::blocks
