#pragma once
// The SpikeGTr and GTr trunks: one transformer layer over the valid rows of a Layout.
#include "snn/blocks/attention.h"
#include "snn/blocks/gate.h"
#include "snn/blocks/layer_norm.h"

namespace casrl::snn::blocks {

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
  Mat<S> cur_kv, cur_q, cur_e, cur_m;                     // input currents, one buffer per shape (no reallocation)
  Mat<S> go1, gm2, gm1, ges, ga1, gu, gq, gkv, gce;       // backward scratch
  SpikeOperand<S> op_e, op_u, op_o1, op_m1;                // inputs of kv|q, proj, mlp1, mlp2 (all but u binary)
  SpikeLinearScratch sl;

  void add_params(ParamSet<S>& ps, const std::string& prefix, const SpikeTrunkConfig& c) {
    cfg = c;
    const int E = c.emb, I = c.heads * c.head_dim, M = c.mlp_hidden;
    embed = add_linear(ps, prefix + ".embed", E, kOtherDim);
    kv = add_linear(ps, prefix + ".kv", 2 * I, E);
    q = add_linear(ps, prefix + ".q", I, E);
    proj = add_linear(ps, prefix + ".proj", E, I);
    g1.add_params(ps, prefix + ".gate1", E, c.gate_bias, true);
    mlp1 = add_linear(ps, prefix + ".mlp1", M, E);
    mlp2 = add_linear(ps, prefix + ".mlp2", E, M);
    g2.add_params(ps, prefix + ".gate2", E, c.gate_bias, true);
    if (c.freeze_spike_mlp) {
      set_trainable(ps, mlp1, false);
      set_trainable(ps, mlp2, false);
    }
    att.H = c.heads;
    att.Dh = c.head_dim;
  }

  // Layer-major: each layer runs all T steps (one GEMM over T * P columns), then the next layer.
  // Returns o2 [E x T*P].
  const Mat<S>& forward(const ParamSet<S>& ps, const Layout& lay, int steps, const Batch<S>& batch) {
    T = steps;
    P = lay.P;
    pack_other(batch, lay, X);
    const S one(1);
    const Idx TP = static_cast<Idx>(T) * P;
    ce.resize(cfg.emb, P);
    detail::linear(ps, embed, X, ce);
    neuron_forward(Spike::R, one, T, ce, P, e_v, e_s);
    auto layer = [&](const Lin& l, SpikeOperand<S>& in, const Mat<S>& x, bool binary, Mat<S>& cur, Spike k, Mat<S>& v,
                     Mat<S>& sp) {
      in.set(x, binary);
      cur.resize(l.out, TP);
      spike_linear(ps, l, in, cur, false, sl);
      neuron_forward(k, one, T, cur, P, v, sp);
    };
    layer(kv, op_e, e_s, true, cur_kv, Spike::S, kv_v, kv_s);
    spike_linear(ps, q, op_e, cur_q, false, sl);
    neuron_forward(Spike::S, one, T, cur_q, P, q_v, q_s);
    att.forward(lay, T, q_s, kv_s, u);
    layer(proj, op_u, u, false, cur_e, Spike::R, a1_v, a1_s);
    g1.forward(ps, e_s, a1_s);
    layer(mlp1, op_o1, g1.o, true, cur_m, Spike::R, m1_v, m1_s);
    layer(mlp2, op_m1, m1_s, true, cur_e, Spike::R, m2_v, m2_s);
    g2.forward(ps, g1.o, m2_s);
    return g2.o;
  }

  // go2 [E x T*P] -> parameter gradients; gX [7 x P] (optional) overwritten.
  void backward(ParamSet<S>& ps, const Layout& lay, const Mat<S>& go2, Mat<S>* gX) {
    using detail::W;
    const S one(1);
    g2.backward(ps, g1.o, m2_s, go2, go1, gm2);
    detail::neuron_backward(Spike::R, one, T, m2_v, m2_s, gm2);
    spike_linear_grad(ps, mlp2, op_m1, gm2, sl);
    gm1.noalias() = W(ps, mlp2).transpose() * gm2;
    detail::neuron_backward(Spike::R, one, T, m1_v, m1_s, gm1);
    spike_linear_grad(ps, mlp1, op_o1, gm1, sl);
    go1.noalias() += W(ps, mlp1).transpose() * gm1;
    g1.backward(ps, e_s, a1_s, go1, ges, ga1);
    detail::neuron_backward(Spike::R, one, T, a1_v, a1_s, ga1);
    spike_linear_grad(ps, proj, op_u, ga1, sl);
    gu.noalias() = W(ps, proj).transpose() * ga1;
    att.backward(lay, q_s, kv_s, gu, gq, gkv);
    detail::neuron_backward(Spike::S, one, T, kv_v, kv_s, gkv);
    spike_linear_grad(ps, kv, op_e, gkv, sl);
    ges.noalias() += W(ps, kv).transpose() * gkv;
    detail::neuron_backward(Spike::S, one, T, q_v, q_s, gq);
    spike_linear_grad(ps, q, op_e, gq, sl);
    ges.noalias() += W(ps, q).transpose() * gq;
    detail::neuron_backward(Spike::R, one, T, e_v, e_s, ges);
    sum_steps(ges, T, P, gce);
    detail::linear_grad_params(ps, embed, X, gce);
    if (gX != nullptr) gX->noalias() = W(ps, embed).transpose() * gce;
  }

  // Spike counts of the last forward: emb, kv, q, att, a1, g1r, g1z, g1h, o1, m1, m2, g2r, g2z, g2h, o2.
  void counts(const Layout& lay, std::vector<LayerSpikes>& out) const {
    out.push_back(count_spikes("emb", e_s));
    out.push_back(count_spikes("kv", kv_s));
    out.push_back(count_spikes("q", q_s));
    LayerSpikes a = count_spikes("att", Eigen::Map<const Vec<S>>(att.s.data(), static_cast<Idx>(att.s.size())));
    a.slots = att.pairs(lay);
    out.push_back(a);
    out.push_back(count_spikes("a1", a1_s));
    for (const auto* g : {&g1, &g2}) {
      const std::string k = g == &g1 ? "g1" : "g2";
      out.push_back(count_spikes(k + "r", g->r));
      out.push_back(count_spikes(k + "z", g->z));
      out.push_back(count_spikes(k + "h", g->h));
      if (g == &g1) {
        out.push_back(count_spikes("o1", g1.o));
        out.push_back(count_spikes("m1", m1_s));
        out.push_back(count_spikes("m2", m2_s));
      }
    }
    out.push_back(count_spikes("o2", g2.o));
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
  Mat<S> go1, gm, gm1, gl2, tmp, ge, ga1, gu, gq, gkv, gx1;  // scratch

  void add_params(ParamSet<S>& ps, const std::string& prefix, const GtrTrunkConfig& c) {
    cfg = c;
    const int E = c.emb, I = c.heads * c.head_dim, M = c.mlp_hidden;
    embed = add_linear(ps, prefix + ".embed", E, kOtherDim);
    ln1.add_params(ps, prefix + ".ln1", E, c.ln_eps);
    kv = add_linear(ps, prefix + ".kv", 2 * I, E);
    q = add_linear(ps, prefix + ".q", I, E);
    proj = add_linear(ps, prefix + ".proj", E, I);
    g1.add_params(ps, prefix + ".gate1", E, c.gate_bias, false);
    ln2.add_params(ps, prefix + ".ln2", E, c.ln_eps);
    mlp1 = add_linear(ps, prefix + ".mlp1", M, E);
    mlp2 = add_linear(ps, prefix + ".mlp2", E, M);
    g2.add_params(ps, prefix + ".gate2", E, c.gate_bias, false);
    att.H = c.heads;
    att.Dh = c.head_dim;
  }

  // Returns o2 [E x P].
  const Mat<S>& forward(const ParamSet<S>& ps, const Layout& lay, const Batch<S>& batch) {
    pack_other(batch, lay, X);
    const Idx P = lay.P;
    auto relu_linear = [&](const Lin& l, const Mat<S>& in, Mat<S>& out) {
      out.resize(l.out, P);
      detail::linear(ps, l, in, out);
      out = out.cwiseMax(S(0));
    };
    relu_linear(embed, X, e);
    ln1.forward(ps, e, x1);
    kvo.resize(kv.out, P);
    detail::linear(ps, kv, x1, kvo);
    qo.resize(q.out, P);
    detail::linear(ps, q, x1, qo);
    att.forward(lay, qo, kvo, u);
    relu_linear(proj, u, a1);
    g1.forward(ps, e, a1);
    ln2.forward(ps, g1.o, l2);
    relu_linear(mlp1, l2, m1);
    relu_linear(mlp2, m1, m);
    g2.forward(ps, g1.o, m);
    return g2.o;
  }

  // go2 [E x P] -> parameter gradients; gX [7 x P] (optional) overwritten.
  void backward(ParamSet<S>& ps, const Layout& lay, const Mat<S>& go2, Mat<S>* gX) {
    using detail::W;
    g2.backward(ps, g1.o, m, go2, go1, gm);
    relu_back(m, gm);
    detail::linear_grad_params(ps, mlp2, m1, gm);
    gm1.noalias() = W(ps, mlp2).transpose() * gm;
    relu_back(m1, gm1);
    detail::linear_grad_params(ps, mlp1, l2, gm1);
    gl2.noalias() = W(ps, mlp1).transpose() * gm1;
    ln2.backward(ps, gl2, tmp);
    go1 += tmp;
    g1.backward(ps, e, a1, go1, ge, ga1);
    relu_back(a1, ga1);
    detail::linear_grad_params(ps, proj, u, ga1);
    gu.noalias() = W(ps, proj).transpose() * ga1;
    att.backward(lay, qo, kvo, gu, gq, gkv);
    detail::linear_grad_params(ps, kv, x1, gkv);
    detail::linear_grad_params(ps, q, x1, gq);
    gx1.noalias() = W(ps, kv).transpose() * gkv;
    gx1.noalias() += W(ps, q).transpose() * gq;
    ln1.backward(ps, gx1, tmp);
    ge += tmp;
    relu_back(e, ge);
    detail::linear_grad_params(ps, embed, X, ge);
    if (gX != nullptr) gX->noalias() = W(ps, embed).transpose() * ge;
  }
};

}  // namespace casrl::snn::blocks
