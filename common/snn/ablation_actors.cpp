#include "snn/ablation_actors.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "core/error.h"
#include "snn/detail/ablation_blocks.h"

namespace casrl::snn {

using blocks::Idx;
using blocks::uz;
using detail::Lin;
using detail::Mat;
using detail::Spike;

namespace {

void check_dlogits(const char* who, bool valid, std::size_t got, Idx B, int K) {
  if (!valid) throw Error(std::string(who) + "::backward called without a forward pass");
  if (got != static_cast<std::size_t>(B) * uz(K)) {
    throw Error(std::string(who) + "::backward: dlogits has " + std::to_string(got) + " values, expected B*K = " +
                std::to_string(static_cast<std::size_t>(B) * uz(K)));
  }
}

template <class S>
LayerSpikes count_spikes(const char* name, const Mat<S>& s) {
  LayerSpikes l;
  l.layer = name;
  l.count = static_cast<std::int64_t>(std::llround(static_cast<double>(s.sum())));
  l.slots = static_cast<std::int64_t>(s.size());
  return l;
}

template <class S>
void head_counts(const blocks::SpikeHead<S>& h, std::vector<LayerSpikes>& out) {
  out.push_back(count_spikes("fc1", h.a_s));
  out.push_back(count_spikes("host", h.h_s));
  out.push_back(count_spikes("fc2", h.f_s));
}

int half_width(int w) { return std::max(1, w / 2); }

}  // namespace

GtrDnnConfig gtr_dnn_config(const ActorConfig& a) {
  validate(a);
  GtrDnnConfig c;
  c.emb = half_width(a.emb);
  c.heads = a.heads;
  c.head_dim = a.head_dim;
  c.mlp_hidden = half_width(a.mlp_hidden);
  c.fc1 = half_width(a.atf);
  c.fc2 = half_width(a.fc2);
  c.n_actions = a.n_actions;
  c.gate_bias = a.gate_bias;
  return c;
}

GtrDnnConfig gtr_dnn_wide_config(const ActorConfig& a) {
  validate(a);
  GtrDnnConfig c;
  c.emb = a.emb;
  c.heads = a.heads;
  c.head_dim = a.head_dim;
  c.mlp_hidden = a.mlp_hidden;
  c.fc1 = a.atf;
  c.fc2 = a.fc2;
  c.n_actions = a.n_actions;
  c.gate_bias = a.gate_bias;
  return c;
}

// ---------------------------------------------------------------------------------------------------------------
// SpikeGtr-mean (§6.7.2)

template <class S>
struct SpikeGtrMeanActor<S>::Impl {
  ActorConfig cfg;
  blocks::SpikeGtrTrunk<S> trunk;
  Lin fc1;
  blocks::SpikeHead<S> head;
  blocks::Layout lay;
  std::vector<S> scale;
  Mat<S> pooled;  // per-step firing rate over the valid rows [E x T*B]
  bool valid = false;
};

template <class S>
SpikeGtrMeanActor<S>::SpikeGtrMeanActor(const ActorConfig& cfg) : impl_(std::make_unique<Impl>()) {
  validate(cfg);
  Impl& m = *impl_;
  m.cfg = cfg;
  blocks::SpikeTrunkConfig tc;
  tc.emb = cfg.emb;
  tc.heads = cfg.heads;
  tc.head_dim = cfg.head_dim;
  tc.mlp_hidden = cfg.mlp_hidden;
  tc.gate_bias = cfg.gate_bias;
  tc.freeze_spike_mlp = cfg.freeze_spike_mlp;
  m.trunk.add_params(this->ps_, "actor.enc", tc);
  m.fc1 = blocks::add_linear(this->ps_, "actor.fc1", cfg.atf, cfg.emb);
  m.head.add_params(this->ps_, "actor", cfg.atf, cfg.host_hidden, cfg.fc2, cfg.n_actions);
}

template <class S>
SpikeGtrMeanActor<S>::~SpikeGtrMeanActor() = default;

template <class S>
int SpikeGtrMeanActor<S>::n_actions() const {
  return impl_->cfg.n_actions;
}

template <class S>
void SpikeGtrMeanActor<S>::forward(const Batch<S>& batch, std::vector<S>& logits) {
  batch.check("actor input");
  Impl& m = *impl_;
  const int T = m.cfg.T;
  m.lay.build(batch.lengths, batch.N_max);
  const Mat<S>& o2 = m.trunk.forward(this->ps_, m.lay, T, blocks::pack_other(batch, m.lay));
  m.scale = blocks::mean_scale<S>(m.lay.len);
  blocks::pool_rows(m.lay, T, o2, m.scale, m.pooled);
  Mat<S> cur(m.cfg.atf, m.pooled.cols());
  detail::linear(this->ps_, m.fc1, m.pooled, cur);  // bias once
  m.head.forward(this->ps_, T, blocks::pack_host(batch), cur, logits);
  m.valid = true;
}

template <class S>
void SpikeGtrMeanActor<S>::backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
  Impl& m = *impl_;
  check_dlogits("SpikeGtrMeanActor", m.valid, dlogits.size(), m.lay.B, m.cfg.n_actions);
  Mat<S> gcur, gH;
  m.head.backward(this->ps_, dlogits, gcur, dhost != nullptr ? &gH : nullptr);
  detail::linear_grad_params(this->ps_, m.fc1, m.pooled, gcur);
  const Mat<S> gpool = detail::W(this->ps_, m.fc1).transpose() * gcur;
  Mat<S> go2, gX;
  blocks::pool_rows_back(m.lay, m.cfg.T, gpool, m.scale, go2);
  m.trunk.backward(this->ps_, m.lay, go2, gX);
  if (dhost != nullptr) blocks::unpack_host_grad(gH, *dhost);
  if (dother != nullptr) blocks::unpack_other_grad(m.lay, gX, *dother);
}

template <class S>
std::vector<LayerSpikes> SpikeGtrMeanActor<S>::spike_counts() const {
  const Impl& m = *impl_;
  std::vector<LayerSpikes> out;
  if (!m.valid) return out;
  const auto& t = m.trunk;
  out.push_back(count_spikes("emb", t.e_s));
  out.push_back(count_spikes("kv", t.kv_s));
  out.push_back(count_spikes("q", t.q_s));
  {
    LayerSpikes l;
    l.layer = "att";
    double sum = 0.0;
    for (S v : t.att.s) sum += static_cast<double>(v);
    l.count = static_cast<std::int64_t>(std::llround(sum));
    for (int n : m.lay.len) l.slots += static_cast<std::int64_t>(m.cfg.T) * m.cfg.heads * n * (n + 1) / 2;  // unmasked pairs
    out.push_back(l);
  }
  out.push_back(count_spikes("a1", t.a1_s));
  out.push_back(count_spikes("g1r", t.g1.r));
  out.push_back(count_spikes("g1z", t.g1.z));
  out.push_back(count_spikes("g1h", t.g1.h));
  out.push_back(count_spikes("o1", t.g1.o));
  out.push_back(count_spikes("m1", t.m1_s));
  out.push_back(count_spikes("m2", t.m2_s));
  out.push_back(count_spikes("g2r", t.g2.r));
  out.push_back(count_spikes("g2z", t.g2.z));
  out.push_back(count_spikes("g2h", t.g2.h));
  out.push_back(count_spikes("o2", t.g2.o));
  head_counts(m.head, out);
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// ATF only (§6.7.3)

template <class S>
struct AtfOnlyActor<S>::Impl {
  ActorConfig cfg;
  Lin embed, fc1;
  blocks::SpikeHead<S> head;
  blocks::Layout lay;
  std::vector<S> ones;
  Mat<S> X, ce, e_v, e_s, summed;  // summed: spikes summed over the valid rows [E x T*B]
  bool valid = false;
};

template <class S>
AtfOnlyActor<S>::AtfOnlyActor(const ActorConfig& cfg) : impl_(std::make_unique<Impl>()) {
  validate(cfg);
  Impl& m = *impl_;
  m.cfg = cfg;
  m.embed = blocks::add_linear(this->ps_, "actor.enc.embed", cfg.emb, kOtherDim);
  m.fc1 = blocks::add_linear(this->ps_, "actor.fc1", cfg.atf, cfg.emb);
  m.head.add_params(this->ps_, "actor", cfg.atf, cfg.host_hidden, cfg.fc2, cfg.n_actions);
}

template <class S>
AtfOnlyActor<S>::~AtfOnlyActor() = default;

template <class S>
int AtfOnlyActor<S>::n_actions() const {
  return impl_->cfg.n_actions;
}

template <class S>
void AtfOnlyActor<S>::forward(const Batch<S>& batch, std::vector<S>& logits) {
  batch.check("actor input");
  Impl& m = *impl_;
  const int T = m.cfg.T, A = m.cfg.atf;
  m.lay.build(batch.lengths, batch.N_max);
  m.X = blocks::pack_other(batch, m.lay);
  m.ce.resize(m.cfg.emb, m.lay.P);
  detail::linear(this->ps_, m.embed, m.X, m.ce);
  // LIF with leak 0.5 (BaseNet mem_update), unlike SpikGTrAN's IF embedding.
  blocks::neuron_forward(Spike::R, S(0.5), T, m.ce, m.lay.P, m.e_v, m.e_s);
  m.ones.assign(uz(m.lay.B), S(1));
  blocks::pool_rows(m.lay, T, m.e_s, m.ones, m.summed);
  // c_t = W sum_i s_i + n b: the bias is counted once per valid agent.
  Mat<S> cur(A, m.summed.cols());
  cur.noalias() = detail::W(this->ps_, m.fc1) * m.summed;
  const auto bias = detail::bvec(this->ps_, m.fc1.b, A);
  for (int t = 0; t < T; ++t) {
    for (int b = 0; b < m.lay.B; ++b) cur.col(static_cast<Idx>(t) * m.lay.B + b) += static_cast<S>(m.lay.len[uz(b)]) * bias;
  }
  m.head.forward(this->ps_, T, blocks::pack_host(batch), cur, logits);
  m.valid = true;
}

template <class S>
void AtfOnlyActor<S>::backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
  Impl& m = *impl_;
  check_dlogits("AtfOnlyActor", m.valid, dlogits.size(), m.lay.B, m.cfg.n_actions);
  const int T = m.cfg.T, A = m.cfg.atf;
  Mat<S> gcur, gH;
  m.head.backward(this->ps_, dlogits, gcur, dhost != nullptr ? &gH : nullptr);
  detail::gW(this->ps_, m.fc1).noalias() += gcur * m.summed.transpose();
  auto gb = detail::gvec(this->ps_, m.fc1.b, A);
  for (int t = 0; t < T; ++t) {
    for (int b = 0; b < m.lay.B; ++b) gb += static_cast<S>(m.lay.len[uz(b)]) * gcur.col(static_cast<Idx>(t) * m.lay.B + b);
  }
  const Mat<S> gsum = detail::W(this->ps_, m.fc1).transpose() * gcur;
  Mat<S> ges;
  blocks::pool_rows_back(m.lay, T, gsum, m.ones, ges);
  detail::neuron_backward(Spike::R, S(0.5), T, m.e_v, m.e_s, ges);
  const Mat<S> gce = blocks::sum_steps(ges, T, m.lay.P);
  detail::linear_grad_params(this->ps_, m.embed, m.X, gce);
  if (dhost != nullptr) blocks::unpack_host_grad(gH, *dhost);
  if (dother != nullptr) {
    const Mat<S> gX = detail::W(this->ps_, m.embed).transpose() * gce;
    blocks::unpack_other_grad(m.lay, gX, *dother);
  }
}

template <class S>
std::vector<LayerSpikes> AtfOnlyActor<S>::spike_counts() const {
  const Impl& m = *impl_;
  std::vector<LayerSpikes> out;
  if (!m.valid) return out;
  out.push_back(count_spikes("emb", m.e_s));
  head_counts(m.head, out);
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// SpikeLSTM (§6.7.1)

template <class S>
struct SpikeLstmActor<S>::Impl {
  ActorConfig cfg;
  blocks::LstmLayer<S> lstm;
  Lin fc1;
  blocks::SpikeHead<S> head;
  blocks::SeqLayout seq;
  Mat<S> Y;  // readout h after row n'-1 [hidden x B]
  bool valid = false;
};

template <class S>
SpikeLstmActor<S>::SpikeLstmActor(const ActorConfig& cfg) : impl_(std::make_unique<Impl>()) {
  validate(cfg);
  Impl& m = *impl_;
  m.cfg = cfg;
  m.lstm.spiking = true;
  m.lstm.add_params(this->ps_, "actor.enc.lstm", kOtherDim, cfg.emb);
  m.fc1 = blocks::add_linear(this->ps_, "actor.fc1", cfg.atf, cfg.emb);
  m.head.add_params(this->ps_, "actor", cfg.atf, cfg.host_hidden, cfg.fc2, cfg.n_actions);
}

template <class S>
SpikeLstmActor<S>::~SpikeLstmActor() = default;

template <class S>
int SpikeLstmActor<S>::n_actions() const {
  return impl_->cfg.n_actions;
}

template <class S>
void SpikeLstmActor<S>::forward(const Batch<S>& batch, std::vector<S>& logits) {
  batch.check("actor input");
  Impl& m = *impl_;
  m.seq.build(batch.lengths, batch.N_max);
  m.lstm.forward(this->ps_, m.seq, blocks::pack_other(batch, m.seq));
  m.Y.resize(m.cfg.emb, m.seq.B);
  for (int b = 0; b < m.seq.B; ++b) m.Y.col(b) = m.lstm.Hh.col(m.seq.last(b));
  Mat<S> cur(m.cfg.atf, m.seq.B);
  detail::linear(this->ps_, m.fc1, m.Y, cur);  // the same current at every step
  m.head.forward(this->ps_, m.cfg.T, blocks::pack_host(batch), cur, logits);
  m.valid = true;
}

template <class S>
void SpikeLstmActor<S>::backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
  Impl& m = *impl_;
  check_dlogits("SpikeLstmActor", m.valid, dlogits.size(), m.seq.B, m.cfg.n_actions);
  Mat<S> gcur, gH;
  m.head.backward(this->ps_, dlogits, gcur, dhost != nullptr ? &gH : nullptr);
  const Mat<S> gc = blocks::sum_steps(gcur, m.cfg.T, m.seq.B);
  detail::linear_grad_params(this->ps_, m.fc1, m.Y, gc);
  const Mat<S> gY = detail::W(this->ps_, m.fc1).transpose() * gc;
  Mat<S> gh = Mat<S>::Zero(m.cfg.emb, m.seq.P);
  for (int b = 0; b < m.seq.B; ++b) gh.col(m.seq.last(b)) = gY.col(b);
  Mat<S> gX;
  m.lstm.backward(this->ps_, m.seq, std::move(gh), gX);
  if (dhost != nullptr) blocks::unpack_host_grad(gH, *dhost);
  if (dother != nullptr) blocks::unpack_other_grad(m.seq, gX, *dother);
}

template <class S>
std::vector<LayerSpikes> SpikeLstmActor<S>::spike_counts() const {
  const Impl& m = *impl_;
  std::vector<LayerSpikes> out;
  if (!m.valid) return out;
  const int Hd = m.cfg.emb;
  const char* names[4] = {"lstm_i", "lstm_f", "lstm_g", "lstm_o"};
  for (int k = 0; k < 4; ++k) out.push_back(count_spikes(names[k], Mat<S>(m.lstm.G.middleRows(k * Hd, Hd))));
  head_counts(m.head, out);
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// GTr DNN (§6.7.4)

template <class S>
struct GtrDnnActor<S>::Impl {
  GtrDnnConfig cfg;
  blocks::GtrTrunk<S> trunk;
  blocks::ReluHead<S> head;
  blocks::Layout lay;
  std::vector<S> scale;
  bool valid = false;
};

template <class S>
GtrDnnActor<S>::GtrDnnActor(const GtrDnnConfig& cfg, std::string encoder_name)
    : name_(std::move(encoder_name)), impl_(std::make_unique<Impl>()) {
  for (int w : {cfg.emb, cfg.heads, cfg.head_dim, cfg.mlp_hidden, cfg.fc1, cfg.fc2, cfg.n_actions}) {
    if (w <= 0) throw UsageError("GTr DNN actor: every width must be positive, got " + std::to_string(w));
  }
  Impl& m = *impl_;
  m.cfg = cfg;
  blocks::GtrTrunkConfig tc;
  tc.emb = cfg.emb;
  tc.heads = cfg.heads;
  tc.head_dim = cfg.head_dim;
  tc.mlp_hidden = cfg.mlp_hidden;
  tc.gate_bias = cfg.gate_bias;
  tc.ln_eps = cfg.ln_eps;
  m.trunk.add_params(this->ps_, "actor.enc", tc);
  m.head.add_params(this->ps_, "actor", cfg.emb, cfg.fc1, cfg.fc2, cfg.n_actions);
}

template <class S>
GtrDnnActor<S>::~GtrDnnActor() = default;

template <class S>
int GtrDnnActor<S>::n_actions() const {
  return impl_->cfg.n_actions;
}

template <class S>
void GtrDnnActor<S>::forward(const Batch<S>& batch, std::vector<S>& logits) {
  batch.check("actor input");
  Impl& m = *impl_;
  m.lay.build(batch.lengths, batch.N_max);
  const Mat<S>& o2 = m.trunk.forward(this->ps_, m.lay, blocks::pack_other(batch, m.lay));
  m.scale = blocks::mean_scale<S>(m.lay.len);
  Mat<S> pooled;
  blocks::pool_rows(m.lay, 1, o2, m.scale, pooled);
  m.head.forward(this->ps_, blocks::pack_host(batch), std::move(pooled), logits);
  m.valid = true;
}

template <class S>
void GtrDnnActor<S>::backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
  Impl& m = *impl_;
  check_dlogits("GtrDnnActor", m.valid, dlogits.size(), m.lay.B, m.cfg.n_actions);
  Mat<S> gpool, gH, go2, gX;
  m.head.backward(this->ps_, dlogits, gpool, dhost != nullptr ? &gH : nullptr);
  blocks::pool_rows_back(m.lay, 1, gpool, m.scale, go2);
  m.trunk.backward(this->ps_, m.lay, go2, gX);
  if (dhost != nullptr) blocks::unpack_host_grad(gH, *dhost);
  if (dother != nullptr) blocks::unpack_other_grad(m.lay, gX, *dother);
}

template class SpikeGtrMeanActor<float>;
template class SpikeGtrMeanActor<double>;
template class AtfOnlyActor<float>;
template class AtfOnlyActor<double>;
template class SpikeLstmActor<float>;
template class SpikeLstmActor<double>;
template class GtrDnnActor<float>;
template class GtrDnnActor<double>;

}  // namespace casrl::snn
