#include "snn/actor.h"

#include <cmath>

#include "core/error.h"
#include "snn/detail/eigen_ops.h"

namespace casrl::snn {

using detail::Lin;
using detail::Mat;
using detail::Spike;

namespace {

double fan_bound(int fan_in) { return 1.0 / std::sqrt(static_cast<double>(fan_in)); }

// Registers name.weight [out,in] (+ name.bias [out]) with PyTorch-default init bounds.
template <class S>
Lin add_linear(ParamSet<S>& ps, const std::string& name, int out, int in, bool bias = true) {
  Lin l;
  l.out = out;
  l.in = in;
  const double b = fan_bound(in);
  l.w = ps.add(name + ".weight", {out, in}, -b, b);
  if (bias) l.b = ps.add(name + ".bias", {out}, -b, b);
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

// Caches of one spiking gating unit over all steps ([E x T*P]).
template <class S>
struct GateCache {
  Mat<S> r_pre, z_pre, h_pre, r, z, h, rx, o;
  void resize(int E, int cols) {
    for (Mat<S>* m : {&r_pre, &z_pre, &h_pre, &r, &z, &h, &rx, &o}) m->resize(E, cols);
  }
};

// Spiking gate (Eq. 10) for the column block [c0, c0 + n): r, z, h are Heaviside (G) of their pre-activations.
template <class S>
void gate_forward(const ParamSet<S>& ps, const GateIdx& g, const Mat<S>& xall, const Mat<S>& yall, GateCache<S>& c,
                  Eigen::Index c0, Eigen::Index n) {
  using detail::W;
  const auto x = xall.middleCols(c0, n);
  const auto y = yall.middleCols(c0, n);
  const Eigen::Index E = x.rows();
  auto rp = c.r_pre.middleCols(c0, n);
  auto zp = c.z_pre.middleCols(c0, n);
  auto hp = c.h_pre.middleCols(c0, n);
  rp.noalias() = W(ps, g.Wr) * y;
  rp.noalias() += W(ps, g.Ur) * x;
  zp.noalias() = W(ps, g.Wz) * y;
  zp.noalias() += W(ps, g.Uz) * x;
  zp.colwise() -= detail::bvec(ps, g.bg, static_cast<int>(E));
  auto r = c.r.middleCols(c0, n);
  auto z = c.z.middleCols(c0, n);
  auto rx = c.rx.middleCols(c0, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = 0; i < E; ++i) {
      r(i, j) = detail::fire(Spike::G, rp(i, j));
      z(i, j) = detail::fire(Spike::G, zp(i, j));
      rx(i, j) = r(i, j) * x(i, j);
    }
  }
  hp.noalias() = W(ps, g.Wg) * y;
  hp.noalias() += W(ps, g.Ug) * rx;
  auto h = c.h.middleCols(c0, n);
  auto o = c.o.middleCols(c0, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = 0; i < E; ++i) {
      h(i, j) = detail::fire(Spike::G, hp(i, j));
      o(i, j) = (S(1) - z(i, j)) * x(i, j) + z(i, j) * h(i, j);
    }
  }
}

// Backward of the spiking gate over all cached columns. gx, gy are overwritten.
// Temporaries of gate_backward, kept between calls (no large allocations per step).
template <class S>
struct GateScratch {
  Mat<S> gz, ghp, grx, grp;
};

template <class S>
void gate_backward(ParamSet<S>& ps, const GateIdx& g, const Mat<S>& x, const Mat<S>& y, const GateCache<S>& c,
                   const Mat<S>& go, Mat<S>& gx, Mat<S>& gy, GateScratch<S>& sc) {
  using detail::gW;
  using detail::W;
  const Eigen::Index E = x.rows(), n = x.cols();
  Mat<S>& gz = sc.gz;
  Mat<S>& ghp = sc.ghp;
  gz.resize(E, n);
  ghp.resize(E, n);
  gx.resize(E, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = 0; i < E; ++i) {
      const S gg = go(i, j);
      gz(i, j) = gg * (c.h(i, j) - x(i, j)) * detail::surrogate(Spike::G, c.z_pre(i, j));
      ghp(i, j) = gg * c.z(i, j) * detail::surrogate(Spike::G, c.h_pre(i, j));
      gx(i, j) = gg * (S(1) - c.z(i, j));
    }
  }
  // While no z gate fires (the usual state at b_g = 2), the h and r paths carry no gradient: skip their GEMMs.
  const bool h_path = !ghp.isZero(S(0));
  if (h_path) {
    gW(ps, g.Wg).noalias() += ghp * y.transpose();
    gW(ps, g.Ug).noalias() += ghp * c.rx.transpose();
    gy.noalias() = W(ps, g.Wg).transpose() * ghp;
    Mat<S>& grx = sc.grx;
    grx.noalias() = W(ps, g.Ug).transpose() * ghp;
    Mat<S>& grp = sc.grp;
    grp.resize(E, n);
    for (Eigen::Index j = 0; j < n; ++j) {
      for (Eigen::Index i = 0; i < E; ++i) {
        grp(i, j) = grx(i, j) * x(i, j) * detail::surrogate(Spike::G, c.r_pre(i, j));
        gx(i, j) += grx(i, j) * c.r(i, j);
      }
    }
  } else {
    gy.setZero(E, n);
  }
  gW(ps, g.Wz).noalias() += gz * y.transpose();
  gW(ps, g.Uz).noalias() += gz * x.transpose();
  detail::gvec(ps, g.bg, static_cast<int>(E)).noalias() -= detail::row_sums(gz);
  gy.noalias() += W(ps, g.Wz).transpose() * gz;
  gx.noalias() += W(ps, g.Uz).transpose() * gz;
  if (h_path) {
    const Mat<S>& grp = sc.grp;
    gW(ps, g.Wr).noalias() += grp * y.transpose();
    gW(ps, g.Ur).noalias() += grp * x.transpose();
    gy.noalias() += W(ps, g.Wr).transpose() * grp;
    gx.noalias() += W(ps, g.Ur).transpose() * grp;
  }
}

template <class S>
S sum_all(const Mat<S>& m) {
  return m.sum();
}

}  // namespace

template <class S>
struct Actor<S>::Cache {
  Lin embed, kv, q, proj, mlp1, mlp2, atf, host, fc2, out;
  GateIdx g1, g2;

  // Geometry of the last forward. Position p = off[b] + i holds agent i of sample b.
  int B = 0, N_max = 0, P = 0;
  std::vector<int> len, off;
  std::vector<std::size_t> att_off;  // per sample offset into one step's attention block
  std::size_t natt = 0;              // attention neurons per step: sum_b H * n_b (n_b + 1) / 2

  Mat<S> X, Hst;                                                                 // [7 x P], [4 x B]
  Mat<S> ce, ch;                                                                 // constant currents [E x P], [O x B]
  Mat<S> e_v, e_s, kv_v, kv_s, q_v, q_s, u, a1_v, a1_s, m1_v, m1_s, m2_v, m2_s;  // [F x T*P]
  std::vector<S> att_v, att_s;                                                   // T * natt
  GateCache<S> gc1, gc2;
  Mat<S> sum_o2, atf_cur, atf_v, atf_s, h_v, h_s, f_in, f_v, f_s, out_v;  // [F x T*B]
  bool valid = false;
  // Forward and backward scratch, reused between calls.
  Mat<S> cur_kv, cur_q, cur_e, cur_m, cur_a, cur_f, gout, g, gfin, gh, ga, gch, gH, gsum, go2, go1, gm, gm1, ges, ga1,
      gu, gkv, gq, gce, gX;
  std::vector<S> gatt;
  GateScratch<S> gs;
};

std::vector<std::string> actor_param_names(const ActorConfig& cfg) {
  Actor<double> a(cfg);
  std::vector<std::string> names;
  for (const auto& p : a.params().all()) names.push_back(p.name);
  return names;
}

template <class S>
Actor<S>::Actor(const ActorConfig& cfg) : cfg_(cfg), cache_(std::make_unique<Cache>()) {
  validate(cfg_);
  const int E = cfg.emb, I = cfg.inner(), M = cfg.mlp_hidden;
  Cache& c = *cache_;
  c.embed = add_linear(ps_, "actor.enc.embed", E, kOtherDim);
  c.kv = add_linear(ps_, "actor.enc.kv", 2 * I, E);
  c.q = add_linear(ps_, "actor.enc.q", I, E);
  c.proj = add_linear(ps_, "actor.enc.proj", E, I);
  c.g1 = add_gate(ps_, "actor.enc.gate1", E, cfg.gate_bias);
  c.mlp1 = add_linear(ps_, "actor.enc.mlp1", M, E);
  c.mlp2 = add_linear(ps_, "actor.enc.mlp2", E, M);
  c.g2 = add_gate(ps_, "actor.enc.gate2", E, cfg.gate_bias);
  c.atf = add_linear(ps_, "actor.atf", cfg.atf, E);
  c.host = add_linear(ps_, "actor.host", cfg.host_hidden, kHostDim);
  c.fc2 = add_linear(ps_, "actor.fc2", cfg.fc2, cfg.host_hidden + cfg.atf);
  c.out = add_linear(ps_, "actor.out", cfg.n_actions, cfg.fc2);
  if (cfg.freeze_spike_mlp) {
    for (const Lin& l : {c.mlp1, c.mlp2}) {
      ps_[static_cast<std::size_t>(l.w)].trainable = false;
      ps_[static_cast<std::size_t>(l.b)].trainable = false;
    }
  }
}

template <class S>
Actor<S>::~Actor() = default;
template <class S>
Actor<S>::Actor(Actor&&) noexcept = default;
template <class S>
Actor<S>& Actor<S>::operator=(Actor&&) noexcept = default;

template <class S>
void Actor<S>::forward(const Batch<S>& batch, std::vector<S>& logits) {
  batch.check("actor input");
  Cache& c = *cache_;
  const int T = cfg_.T, E = cfg_.emb, I = cfg_.inner(), H = cfg_.heads, Dh = cfg_.head_dim, M = cfg_.mlp_hidden;
  const int A = cfg_.atf, O = cfg_.host_hidden, F = cfg_.fc2, K = cfg_.n_actions;
  const int B = batch.B;
  c.B = B;
  c.N_max = batch.N_max;
  c.len = batch.lengths;
  c.off.assign(static_cast<std::size_t>(B) + 1, 0);
  c.att_off.assign(static_cast<std::size_t>(B) + 1, 0);
  for (int b = 0; b < B; ++b) {
    const auto n = static_cast<std::size_t>(c.len[static_cast<std::size_t>(b)]);
    c.off[static_cast<std::size_t>(b) + 1] = c.off[static_cast<std::size_t>(b)] + static_cast<int>(n);
    c.att_off[static_cast<std::size_t>(b) + 1] =
        c.att_off[static_cast<std::size_t>(b)] + static_cast<std::size_t>(H) * n * (n + 1) / 2;
  }
  const int P = c.off[static_cast<std::size_t>(B)];
  c.P = P;
  c.natt = c.att_off[static_cast<std::size_t>(B)];
  const int TP = T * P, TB = T * B;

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

  c.ce.resize(E, P);
  detail::linear(ps_, c.embed, c.X, c.ce);
  c.ch.resize(O, B);
  detail::linear(ps_, c.host, c.Hst, c.ch);

  for (Mat<S>* m : {&c.e_v, &c.e_s, &c.a1_v, &c.a1_s, &c.m2_v, &c.m2_s}) m->resize(E, TP);
  for (Mat<S>* m : {&c.kv_v, &c.kv_s}) m->resize(2 * I, TP);
  for (Mat<S>* m : {&c.q_v, &c.q_s, &c.u}) m->resize(I, TP);
  for (Mat<S>* m : {&c.m1_v, &c.m1_s}) m->resize(M, TP);
  c.gc1.resize(E, TP);
  c.gc2.resize(E, TP);
  c.att_v.assign(static_cast<std::size_t>(T) * c.natt, S(0));
  c.att_s.assign(static_cast<std::size_t>(T) * c.natt, S(0));
  c.sum_o2.resize(E, TB);
  for (Mat<S>* m : {&c.atf_cur, &c.atf_v, &c.atf_s}) m->resize(A, TB);
  for (Mat<S>* m : {&c.h_v, &c.h_s}) m->resize(O, TB);
  c.f_in.resize(O + A, TB);
  for (Mat<S>* m : {&c.f_v, &c.f_s}) m->resize(F, TB);
  c.out_v.resize(K, TB);

  // Input currents of one step, one buffer per shape so that nothing is reallocated.
  c.cur_kv.resize(2 * I, P);
  c.cur_q.resize(I, P);
  c.cur_e.resize(E, P);
  c.cur_m.resize(M, P);
  c.cur_a.resize(A, B);
  c.cur_f.resize(F, B);
  const S scale = S(1) / std::sqrt(static_cast<S>(Dh));
  const S one = S(1), half = S(0.5);
  // Steps a reset neuron whose caches are [rows x T*cols] at step t given the current `cur` [rows x cols].
  auto step = [&](Spike k, S lam, Mat<S>& v, Mat<S>& s, const Mat<S>& current, int t, int cols) {
    const std::size_t n = static_cast<std::size_t>(v.rows()) * static_cast<std::size_t>(cols);
    S* vt = v.data() + static_cast<std::size_t>(t) * n;
    S* st = s.data() + static_cast<std::size_t>(t) * n;
    detail::neuron_step(k, lam, t == 0, t > 0 ? vt - n : nullptr, t > 0 ? st - n : nullptr, current.data(), vt, st, n);
  };

  for (int t = 0; t < T; ++t) {
    const Eigen::Index c0 = static_cast<Eigen::Index>(t) * P;
    step(Spike::R, one, c.e_v, c.e_s, c.ce, t, P);
    const auto es = c.e_s.middleCols(c0, P);
    detail::linear(ps_, c.kv, es, c.cur_kv);
    step(Spike::S, one, c.kv_v, c.kv_s, c.cur_kv, t, P);
    detail::linear(ps_, c.q, es, c.cur_q);
    step(Spike::S, one, c.q_v, c.q_s, c.cur_q, t, P);

    // Causal spiking self-attention: one IF-sigmoid neuron per (head, i, j <= i); u[i] = mean over j <= i.
    S* av = c.att_v.data() + static_cast<std::size_t>(t) * c.natt;
    S* as = c.att_s.data() + static_cast<std::size_t>(t) * c.natt;
    for (int b = 0; b < B; ++b) {
      const int n = c.len[static_cast<std::size_t>(b)], o = c.off[static_cast<std::size_t>(b)];
      const std::size_t tri = static_cast<std::size_t>(n) * static_cast<std::size_t>(n + 1) / 2;
      for (int h = 0; h < H; ++h) {
        for (int i = 0; i < n; ++i) {
          const auto qi = c.q_s.col(c0 + o + i).segment(h * Dh, Dh);
          auto ui = c.u.col(c0 + o + i).segment(h * Dh, Dh);
          ui.setZero();
          for (int j = 0; j <= i; ++j) {
            const std::size_t a = c.att_off[static_cast<std::size_t>(b)] + static_cast<std::size_t>(h) * tri +
                                  static_cast<std::size_t>(i) * static_cast<std::size_t>(i + 1) / 2 +
                                  static_cast<std::size_t>(j);
            const S score = scale * qi.dot(c.kv_s.col(c0 + o + j).segment(h * Dh, Dh));
            const S v = t == 0 ? score : av[a - c.natt] * (one - as[a - c.natt]) + score;
            av[a] = v;
            as[a] = detail::fire(Spike::S, v);
            if (as[a] != S(0)) ui += as[a] * c.kv_s.col(c0 + o + j).segment(I + h * Dh, Dh);
          }
          ui *= one / static_cast<S>(i + 1);
        }
      }
    }
    detail::linear(ps_, c.proj, c.u.middleCols(c0, P), c.cur_e);
    step(Spike::R, one, c.a1_v, c.a1_s, c.cur_e, t, P);
    gate_forward(ps_, c.g1, c.e_s, c.a1_s, c.gc1, c0, P);
    detail::linear(ps_, c.mlp1, c.gc1.o.middleCols(c0, P), c.cur_m);
    step(Spike::R, one, c.m1_v, c.m1_s, c.cur_m, t, P);
    detail::linear(ps_, c.mlp2, c.m1_s.middleCols(c0, P), c.cur_e);
    step(Spike::R, one, c.m2_v, c.m2_s, c.cur_e, t, P);
    gate_forward(ps_, c.g2, c.gc1.o, c.m2_s, c.gc2, c0, P);

    // ATF: sum of the valid agents' currents, the bias counted n times.
    const Eigen::Index b0 = static_cast<Eigen::Index>(t) * B;
    for (int b = 0; b < B; ++b) {
      const int n = c.len[static_cast<std::size_t>(b)], o = c.off[static_cast<std::size_t>(b)];
      c.sum_o2.col(b0 + b) = c.gc2.o.middleCols(c0 + o, n).rowwise().sum();
    }
    auto ac = c.atf_cur.middleCols(b0, B);
    ac.noalias() = detail::W(ps_, c.atf) * c.sum_o2.middleCols(b0, B);
    const auto batf = detail::bvec(ps_, c.atf.b, A);
    for (int b = 0; b < B; ++b) ac.col(b) += static_cast<S>(c.len[static_cast<std::size_t>(b)]) * batf;
    c.cur_a = ac;
    step(Spike::R, half, c.atf_v, c.atf_s, c.cur_a, t, B);
    step(Spike::R, half, c.h_v, c.h_s, c.ch, t, B);
    c.f_in.middleCols(b0, B).topRows(O) = c.h_s.middleCols(b0, B);
    c.f_in.middleCols(b0, B).bottomRows(A) = c.atf_s.middleCols(b0, B);
    detail::linear(ps_, c.fc2, c.f_in.middleCols(b0, B), c.cur_f);
    step(Spike::R, half, c.f_v, c.f_s, c.cur_f, t, B);
    auto ov = c.out_v.middleCols(b0, B);
    detail::linear(ps_, c.out, c.f_s.middleCols(b0, B), ov);
    if (t > 0) ov += half * c.out_v.middleCols(b0 - B, B);
  }
  logits.resize(static_cast<std::size_t>(B) * static_cast<std::size_t>(K));
  const Eigen::Index last = static_cast<Eigen::Index>(T - 1) * B;
  for (int b = 0; b < B; ++b) {
    for (int k = 0; k < K; ++k)
      logits[static_cast<std::size_t>(b) * static_cast<std::size_t>(K) + static_cast<std::size_t>(k)] =
          c.out_v(k, last + b);
  }
  c.valid = true;
}

template <class S>
void Actor<S>::backward(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
  Cache& c = *cache_;
  if (!c.valid) throw Error("Actor::backward called without a forward pass");
  const int T = cfg_.T, E = cfg_.emb, I = cfg_.inner(), H = cfg_.heads, Dh = cfg_.head_dim;
  const int O = cfg_.host_hidden, K = cfg_.n_actions;
  const int B = c.B, P = c.P, TB = T * B;
  if (dlogits.size() != static_cast<std::size_t>(B) * static_cast<std::size_t>(K)) {
    throw Error("Actor::backward: dlogits has " + std::to_string(dlogits.size()) + " values, expected B*K");
  }
  using detail::W;
  const S one = S(1), half = S(0.5);

  // Output layer: out_v_t = 0.5 out_v_{t-1} + I_t, so dL/dI_t = 0.5^(T-1-t) dL/dlogits.
  Mat<S>& gout = c.gout;
  gout.resize(K, TB);
  for (int b = 0; b < B; ++b) {
    for (int k = 0; k < K; ++k)
      gout(k, static_cast<Eigen::Index>(T - 1) * B + b) =
          dlogits[static_cast<std::size_t>(b) * static_cast<std::size_t>(K) + static_cast<std::size_t>(k)];
  }
  for (int t = T - 2; t >= 0; --t)
    gout.middleCols(static_cast<Eigen::Index>(t) * B, B) =
        half * gout.middleCols(static_cast<Eigen::Index>(t + 1) * B, B);
  detail::linear_grad_params(ps_, c.out, c.f_s, gout);
  Mat<S>& g = c.g;
  g.noalias() = W(ps_, c.out).transpose() * gout;  // dL/d f_s
  detail::neuron_backward(Spike::R, half, T, c.f_v, c.f_s, g);
  detail::linear_grad_params(ps_, c.fc2, c.f_in, g);
  Mat<S>& gfin = c.gfin;
  gfin.noalias() = W(ps_, c.fc2).transpose() * g;
  Mat<S>& gh = c.gh;
  gh = gfin.topRows(O);
  Mat<S>& ga = c.ga;
  ga = gfin.bottomRows(cfg_.atf);

  // Host layer: constant current, so the current gradient is the sum over steps.
  detail::neuron_backward(Spike::R, half, T, c.h_v, c.h_s, gh);
  Mat<S>& gch = c.gch;
  gch.setZero(O, B);
  for (int t = 0; t < T; ++t) gch += gh.middleCols(static_cast<Eigen::Index>(t) * B, B);
  detail::linear_grad_params(ps_, c.host, c.Hst, gch);
  if (dhost != nullptr) {
    Mat<S>& gH = c.gH;
    gH.noalias() = W(ps_, c.host).transpose() * gch;
    dhost->assign(static_cast<std::size_t>(B) * kHostDim, S(0));
    for (int b = 0; b < B; ++b) {
      for (int k = 0; k < kHostDim; ++k)
        (*dhost)[static_cast<std::size_t>(b) * kHostDim + static_cast<std::size_t>(k)] = gH(k, b);
    }
  }

  // ATF: current = W sum_i o2[i] + n b.
  detail::neuron_backward(Spike::R, half, T, c.atf_v, c.atf_s, ga);
  detail::gW(ps_, c.atf).noalias() += ga * c.sum_o2.transpose();
  {
    auto gb = detail::gvec(ps_, c.atf.b, cfg_.atf);
    for (int t = 0; t < T; ++t) {
      for (int b = 0; b < B; ++b)
        gb += static_cast<S>(c.len[static_cast<std::size_t>(b)]) * ga.col(static_cast<Eigen::Index>(t) * B + b);
    }
  }
  Mat<S>& gsum = c.gsum;
  gsum.noalias() = W(ps_, c.atf).transpose() * ga;  // [E x T*B]
  Mat<S>& go2 = c.go2;
  go2.resize(E, static_cast<Eigen::Index>(T) * P);
  for (int t = 0; t < T; ++t) {
    for (int b = 0; b < B; ++b) {
      for (int i = 0; i < c.len[static_cast<std::size_t>(b)]; ++i) {
        go2.col(static_cast<Eigen::Index>(t) * P + c.off[static_cast<std::size_t>(b)] + i) =
            gsum.col(static_cast<Eigen::Index>(t) * B + b);
      }
    }
  }

  // Gate 2 (x = o1, y = m2 spikes), SpikeMLP, gate 1 (x = embedding spikes, y = a1 spikes).
  Mat<S>& go1 = c.go1;
  Mat<S>& gm = c.gm;
  gate_backward(ps_, c.g2, c.gc1.o, c.m2_s, c.gc2, go2, go1, gm, c.gs);
  detail::neuron_backward(Spike::R, one, T, c.m2_v, c.m2_s, gm);
  detail::linear_grad_params(ps_, c.mlp2, c.m1_s, gm);
  Mat<S>& gm1 = c.gm1;
  gm1.noalias() = W(ps_, c.mlp2).transpose() * gm;
  detail::neuron_backward(Spike::R, one, T, c.m1_v, c.m1_s, gm1);
  detail::linear_grad_params(ps_, c.mlp1, c.gc1.o, gm1);
  go1.noalias() += W(ps_, c.mlp1).transpose() * gm1;
  Mat<S>& ges = c.ges;
  Mat<S>& ga1 = c.ga1;
  gate_backward(ps_, c.g1, c.e_s, c.a1_s, c.gc1, go1, ges, ga1, c.gs);
  detail::neuron_backward(Spike::R, one, T, c.a1_v, c.a1_s, ga1);
  detail::linear_grad_params(ps_, c.proj, c.u, ga1);
  Mat<S>& gu = c.gu;
  gu.noalias() = W(ps_, c.proj).transpose() * ga1;  // [I x T*P]

  // Attention: dL/d att_s and dL/dV, then BPTT of the attention-map neurons, then dL/dQ, dL/dK.
  Mat<S>& gkv = c.gkv;
  gkv.setZero(2 * I, static_cast<Eigen::Index>(T) * P);
  Mat<S>& gq = c.gq;
  gq.setZero(I, static_cast<Eigen::Index>(T) * P);
  std::vector<S>& gatt = c.gatt;
  gatt.assign(static_cast<std::size_t>(T) * c.natt, S(0));
  const S scale = S(1) / std::sqrt(static_cast<S>(Dh));
  auto att_index = [&](int b, int h, int n, int i, int j) {
    return c.att_off[static_cast<std::size_t>(b)] +
           static_cast<std::size_t>(h) * (static_cast<std::size_t>(n) * static_cast<std::size_t>(n + 1) / 2) +
           static_cast<std::size_t>(i) * static_cast<std::size_t>(i + 1) / 2 + static_cast<std::size_t>(j);
  };
  for (int t = 0; t < T; ++t) {
    const Eigen::Index c0 = static_cast<Eigen::Index>(t) * P;
    const S* as = c.att_s.data() + static_cast<std::size_t>(t) * c.natt;
    S* ga_t = gatt.data() + static_cast<std::size_t>(t) * c.natt;
    for (int b = 0; b < B; ++b) {
      const int n = c.len[static_cast<std::size_t>(b)], o = c.off[static_cast<std::size_t>(b)];
      for (int h = 0; h < H; ++h) {
        for (int i = 0; i < n; ++i) {
          const S ci = one / static_cast<S>(i + 1);
          const auto gui = gu.col(c0 + o + i).segment(h * Dh, Dh);
          for (int j = 0; j <= i; ++j) {
            const std::size_t a = att_index(b, h, n, i, j);
            ga_t[a] = ci * gui.dot(c.kv_s.col(c0 + o + j).segment(I + h * Dh, Dh));
            if (as[a] != S(0)) gkv.col(c0 + o + j).segment(I + h * Dh, Dh) += (ci * as[a]) * gui;
          }
        }
      }
    }
  }
  detail::neuron_backward(Spike::S, one, T, c.natt, c.att_v.data(), c.att_s.data(), gatt.data());
  for (int t = 0; t < T; ++t) {
    const Eigen::Index c0 = static_cast<Eigen::Index>(t) * P;
    const S* gs = gatt.data() + static_cast<std::size_t>(t) * c.natt;
    for (int b = 0; b < B; ++b) {
      const int n = c.len[static_cast<std::size_t>(b)], o = c.off[static_cast<std::size_t>(b)];
      for (int h = 0; h < H; ++h) {
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j <= i; ++j) {
            const S gsc = scale * gs[att_index(b, h, n, i, j)];
            if (gsc == S(0)) continue;
            gq.col(c0 + o + i).segment(h * Dh, Dh) += gsc * c.kv_s.col(c0 + o + j).segment(h * Dh, Dh);
            gkv.col(c0 + o + j).segment(h * Dh, Dh) += gsc * c.q_s.col(c0 + o + i).segment(h * Dh, Dh);
          }
        }
      }
    }
  }
  detail::neuron_backward(Spike::S, one, T, c.kv_v, c.kv_s, gkv);
  detail::linear_grad_params(ps_, c.kv, c.e_s, gkv);
  ges.noalias() += W(ps_, c.kv).transpose() * gkv;
  detail::neuron_backward(Spike::S, one, T, c.q_v, c.q_s, gq);
  detail::linear_grad_params(ps_, c.q, c.e_s, gq);
  ges.noalias() += W(ps_, c.q).transpose() * gq;

  // Embedding neurons: constant current.
  detail::neuron_backward(Spike::R, one, T, c.e_v, c.e_s, ges);
  Mat<S>& gce = c.gce;
  gce.setZero(E, P);
  for (int t = 0; t < T; ++t) gce += ges.middleCols(static_cast<Eigen::Index>(t) * P, P);
  detail::linear_grad_params(ps_, c.embed, c.X, gce);
  if (dother != nullptr) {
    Mat<S>& gX = c.gX;
    gX.noalias() = W(ps_, c.embed).transpose() * gce;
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

template <class S>
std::vector<LayerSpikes> Actor<S>::spike_counts() const {
  const Cache& c = *cache_;
  std::vector<LayerSpikes> out;
  auto add = [&](const char* name, const Mat<S>& s) {
    LayerSpikes l;
    l.layer = name;
    l.count = static_cast<std::int64_t>(std::llround(static_cast<double>(s.sum())));
    l.slots = static_cast<std::int64_t>(s.size());
    out.push_back(l);
  };
  if (!c.valid) return out;
  add("emb", c.e_s);
  add("kv", c.kv_s);
  add("q", c.q_s);
  {
    LayerSpikes l;
    l.layer = "att";
    double sum = 0.0;
    for (S v : c.att_s) sum += static_cast<double>(v);
    l.count = static_cast<std::int64_t>(std::llround(sum));
    l.slots = static_cast<std::int64_t>(c.att_s.size());
    out.push_back(l);
  }
  add("a1", c.a1_s);
  add("g1r", c.gc1.r);
  add("g1z", c.gc1.z);
  add("g1h", c.gc1.h);
  add("o1", c.gc1.o);
  add("m1", c.m1_s);
  add("m2", c.m2_s);
  add("g2r", c.gc2.r);
  add("g2z", c.gc2.z);
  add("g2h", c.gc2.h);
  add("o2", c.gc2.o);
  add("atf", c.atf_s);
  add("host", c.h_s);
  add("fc2", c.f_s);
  return out;
}

template <class S>
std::vector<S> Actor<S>::intermediate(const std::string& name, int t) const {
  const Cache& c = *cache_;
  if (!c.valid) throw Error("Actor::intermediate called without a forward pass");
  if (t < 0 || t >= cfg_.T) throw Error("Actor::intermediate: step " + std::to_string(t) + " out of range");
  const int B = c.B, N = c.N_max, P = c.P, H = cfg_.heads;
  const auto NB = static_cast<std::size_t>(B) * static_cast<std::size_t>(N);
  auto per_position = [&](const Mat<S>& m) {
    const auto F = static_cast<std::size_t>(m.rows());
    std::vector<S> out(NB * F, S(0));
    for (int b = 0; b < B; ++b) {
      for (int i = 0; i < c.len[static_cast<std::size_t>(b)]; ++i) {
        const auto col = m.col(static_cast<Eigen::Index>(t) * P + c.off[static_cast<std::size_t>(b)] + i);
        for (std::size_t f = 0; f < F; ++f)
          out[(static_cast<std::size_t>(b) * static_cast<std::size_t>(N) + static_cast<std::size_t>(i)) * F + f] =
              col(static_cast<Eigen::Index>(f));
      }
    }
    return out;
  };
  auto per_sample = [&](const Mat<S>& m) {
    const auto F = static_cast<std::size_t>(m.rows());
    std::vector<S> out(static_cast<std::size_t>(B) * F);
    for (int b = 0; b < B; ++b) {
      for (std::size_t f = 0; f < F; ++f)
        out[static_cast<std::size_t>(b) * F + f] =
            m(static_cast<Eigen::Index>(f), static_cast<Eigen::Index>(t) * B + b);
    }
    return out;
  };
  if (name == "emb") return per_position(c.e_s);
  if (name == "kv") return per_position(c.kv_s);
  if (name == "q") return per_position(c.q_s);
  if (name == "a1") return per_position(c.a1_s);
  if (name == "o1") return per_position(c.gc1.o);
  if (name == "m1") return per_position(c.m1_s);
  if (name == "m2") return per_position(c.m2_s);
  if (name == "o2") return per_position(c.gc2.o);
  if (name == "atf_cur") return per_sample(c.atf_cur);
  if (name == "atf") return per_sample(c.atf_s);
  if (name == "host") return per_sample(c.h_s);
  if (name == "fc2") return per_sample(c.f_s);
  if (name == "out_v") return per_sample(c.out_v);
  if (name == "att") {
    std::vector<S> out(static_cast<std::size_t>(B) * static_cast<std::size_t>(H) * static_cast<std::size_t>(N) *
                           static_cast<std::size_t>(N),
                       S(0));
    const S* as = c.att_s.data() + static_cast<std::size_t>(t) * c.natt;
    for (int b = 0; b < B; ++b) {
      const int n = c.len[static_cast<std::size_t>(b)];
      const std::size_t tri = static_cast<std::size_t>(n) * static_cast<std::size_t>(n + 1) / 2;
      for (int h = 0; h < H; ++h) {
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j <= i; ++j) {
            out[((static_cast<std::size_t>(b) * static_cast<std::size_t>(H) + static_cast<std::size_t>(h)) *
                     static_cast<std::size_t>(N) +
                 static_cast<std::size_t>(i)) *
                    static_cast<std::size_t>(N) +
                static_cast<std::size_t>(j)] =
                as[c.att_off[static_cast<std::size_t>(b)] + static_cast<std::size_t>(h) * tri +
                   static_cast<std::size_t>(i) * static_cast<std::size_t>(i + 1) / 2 + static_cast<std::size_t>(j)];
          }
        }
      }
    }
    return out;
  }
  throw Error("Actor::intermediate: unknown layer " + name);
}

template class Actor<float>;
template class Actor<double>;

}  // namespace casrl::snn
