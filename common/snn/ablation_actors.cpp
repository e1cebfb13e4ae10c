#include "snn/ablation_actors.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "core/error.h"
#include "snn/blocks/blocks.h"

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
// SpikeGtr-mean (§6.7.2): SpikeGTr trunk -> per-step mean over the valid rows -> fc1 (bias once) -> head H

template <class S>
struct SpikeGtrMeanActor<S>::Impl {
  ActorConfig cfg;
  blocks::SpikeGtrNet<S> net;
  bool valid = false;
};

template <class S>
SpikeGtrMeanActor<S>::SpikeGtrMeanActor(const ActorConfig& cfg) : impl_(std::make_unique<Impl>()) {
  validate(cfg);
  impl_->cfg = cfg;
  impl_->net.add_params(this->ps_, cfg, "actor.fc1", blocks::Pool::kMean);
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
  impl_->net.forward(this->ps_, batch, logits);
  impl_->valid = true;
}

template <class S>
void SpikeGtrMeanActor<S>::backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
  check_dlogits("SpikeGtrMeanActor", impl_->valid, dlogits.size(), impl_->net.lay.B, impl_->cfg.n_actions);
  impl_->net.backward(this->ps_, dlogits, dhost, dother);
}

template <class S>
std::vector<LayerSpikes> SpikeGtrMeanActor<S>::spike_counts() const {
  return impl_->valid ? impl_->net.counts("fc1") : std::vector<LayerSpikes>{};
}

// ---------------------------------------------------------------------------------------------------------------
// ATF only (§6.7.3): LIF embedding (leak 0.5, BaseNet mem_update, unlike SpikGTrAN's IF) -> ATF fc1 -> head H

template <class S>
struct AtfOnlyActor<S>::Impl {
  ActorConfig cfg;
  Lin embed;
  blocks::PoolLinear<S> fc1;
  blocks::SpikeHead<S> head;
  blocks::Layout lay;
  Mat<S> X, ce, e_v, e_s, gcur, gH, ges, gce, gX;
  bool valid = false;
};

template <class S>
AtfOnlyActor<S>::AtfOnlyActor(const ActorConfig& cfg) : impl_(std::make_unique<Impl>()) {
  validate(cfg);
  Impl& m = *impl_;
  m.cfg = cfg;
  m.embed = blocks::add_linear(this->ps_, "actor.enc.embed", cfg.emb, kOtherDim);
  m.fc1.add_params(this->ps_, "actor.fc1", cfg.atf, cfg.emb, blocks::Pool::kAtf);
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
  const int T = m.cfg.T;
  m.lay.build(batch.lengths);
  blocks::pack_other(batch, m.lay, m.X);
  m.ce.resize(m.cfg.emb, m.lay.P);
  detail::linear(this->ps_, m.embed, m.X, m.ce);
  blocks::neuron_forward(Spike::R, S(0.5), T, m.ce, m.lay.P, m.e_v, m.e_s);
  m.head.forward(this->ps_, T, batch, m.fc1.forward(this->ps_, m.lay, T, m.e_s), logits);
  m.valid = true;
}

template <class S>
void AtfOnlyActor<S>::backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
  Impl& m = *impl_;
  check_dlogits("AtfOnlyActor", m.valid, dlogits.size(), m.lay.B, m.cfg.n_actions);
  const int T = m.cfg.T;
  m.head.backward(this->ps_, dlogits, m.gcur, dhost != nullptr ? &m.gH : nullptr);
  m.fc1.backward(this->ps_, m.lay, m.gcur, m.ges);
  detail::neuron_backward(Spike::R, S(0.5), T, m.e_v, m.e_s, m.ges);
  blocks::sum_steps(m.ges, T, m.lay.P, m.gce);
  detail::linear_grad_params(this->ps_, m.embed, m.X, m.gce);
  if (dhost != nullptr) blocks::unpack_host_grad(m.gH, *dhost);
  if (dother != nullptr) {
    m.gX.noalias() = detail::W(this->ps_, m.embed).transpose() * m.gce;
    blocks::unpack_other_grad(m.lay, m.gX, *dother);
  }
}

template <class S>
std::vector<LayerSpikes> AtfOnlyActor<S>::spike_counts() const {
  const Impl& m = *impl_;
  std::vector<LayerSpikes> out;
  if (!m.valid) return out;
  out.push_back(blocks::count_spikes("emb", m.e_s));
  m.head.counts("fc1", out);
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
  m.seq.build(batch.lengths);
  m.lstm.forward(this->ps_, m.seq, blocks::pack_other(batch, m.seq));
  m.Y.resize(m.cfg.emb, m.seq.B);
  for (int b = 0; b < m.seq.B; ++b) m.Y.col(b) = m.lstm.Hh.col(m.seq.last(b));
  Mat<S> cur(m.cfg.atf, m.seq.B);
  detail::linear(this->ps_, m.fc1, m.Y, cur);  // the same current at every step
  m.head.forward(this->ps_, m.cfg.T, batch, cur, logits);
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
  for (int k = 0; k < 4; ++k) out.push_back(blocks::count_spikes(names[k], m.lstm.G.middleRows(k * Hd, Hd)));
  m.head.counts("fc1", out);
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// GTr DNN (§6.7.4)

template <class S>
struct GtrDnnActor<S>::Impl {
  GtrDnnConfig cfg;
  blocks::GtrMeanNet<S> net;
  bool valid = false;
};

template <class S>
GtrDnnActor<S>::GtrDnnActor(const GtrDnnConfig& cfg, std::string encoder_name)
    : name_(std::move(encoder_name)), impl_(std::make_unique<Impl>()) {
  for (int w : {cfg.emb, cfg.heads, cfg.head_dim, cfg.mlp_hidden, cfg.fc1, cfg.fc2, cfg.n_actions}) {
    if (w <= 0) throw UsageError("GTr DNN actor: every width must be positive, got " + std::to_string(w));
  }
  impl_->cfg = cfg;
  impl_->net.add_params(this->ps_, "actor", {cfg.emb, cfg.heads, cfg.head_dim, cfg.mlp_hidden, cfg.gate_bias, cfg.ln_eps},
                        cfg.fc1, cfg.fc2, cfg.n_actions);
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
  impl_->net.forward(this->ps_, batch, logits);
  impl_->valid = true;
}

template <class S>
void GtrDnnActor<S>::backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
  check_dlogits("GtrDnnActor", impl_->valid, dlogits.size(), impl_->net.lay.B, impl_->cfg.n_actions);
  impl_->net.backward(this->ps_, dlogits, dhost, dother);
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
