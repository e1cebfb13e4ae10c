#include "snn/lstm_critic.h"

#include <utility>

#include "core/error.h"
#include "snn/blocks/blocks.h"

namespace casrl::snn {

using detail::Mat;

LstmCriticConfig lstm_critic_config(const CriticConfig& c) {
  validate(c);
  LstmCriticConfig l;
  l.hidden = c.fc1;
  l.fc1 = c.fc1;
  l.fc2 = c.fc2;
  return l;
}

template <class S>
struct LstmCritic<S>::Impl {
  blocks::LstmLayer<S> lstm;
  blocks::ReluHead<S> head;
  blocks::SeqLayout seq;
  bool valid = false;
};

template <class S>
LstmCritic<S>::LstmCritic(const LstmCriticConfig& cfg) : cfg_(cfg), impl_(std::make_unique<Impl>()) {
  for (int w : {cfg.hidden, cfg.fc1, cfg.fc2}) {
    if (w <= 0) throw UsageError("LSTM critic: every width must be positive, got " + std::to_string(w));
  }
  impl_->lstm.spiking = false;
  impl_->lstm.add_params(ps_, "critic.enc.lstm", kOtherDim, cfg.hidden);
  impl_->head.add_params(ps_, "critic", cfg.hidden, cfg.fc1, cfg.fc2, 1);
}

template <class S>
LstmCritic<S>::~LstmCritic() = default;

template <class S>
void LstmCritic<S>::forward(const Batch<S>& batch, std::vector<S>& value) {
  batch.check("critic input");
  Impl& m = *impl_;
  m.seq.build(batch.lengths);
  m.lstm.forward(ps_, m.seq, blocks::pack_other(batch, m.seq));
  Mat<S> y(cfg_.hidden, m.seq.B);
  for (int b = 0; b < m.seq.B; ++b) y.col(b) = m.lstm.Hh.col(m.seq.last(b));
  m.head.forward(ps_, batch, y, value);
  m.valid = true;
}

template <class S>
void LstmCritic<S>::backward_inputs(const std::vector<S>& dvalue, std::vector<S>* dhost, std::vector<S>* dother) {
  Impl& m = *impl_;
  if (!m.valid) throw Error("LstmCritic::backward called without a forward pass");
  if (dvalue.size() != blocks::uz(m.seq.B)) {
    throw Error("LstmCritic::backward: dvalue has " + std::to_string(dvalue.size()) + " values, expected B = " +
                std::to_string(m.seq.B));
  }
  Mat<S> gy, gH, gX;
  m.head.backward(ps_, dvalue, gy, dhost != nullptr ? &gH : nullptr);
  Mat<S> gh = Mat<S>::Zero(cfg_.hidden, m.seq.P);
  for (int b = 0; b < m.seq.B; ++b) gh.col(m.seq.last(b)) = gy.col(b);
  m.lstm.backward(ps_, m.seq, std::move(gh), gX);
  if (dhost != nullptr) blocks::unpack_host_grad(gH, *dhost);
  if (dother != nullptr) blocks::unpack_other_grad(m.seq, gX, *dother);
}

template class LstmCritic<float>;
template class LstmCritic<double>;

}  // namespace casrl::snn
