#pragma once
// Role interfaces the learner trains and the rollout acts with: any actor (CASRL's SpikeGTr + ATF, the encoder
// ablations of spec §6.7, the GTr DNN) and any critic (GTrMean, LSTM), selected by name from configuration.
#include <memory>
#include <string>
#include <vector>

#include "snn/actor.h"
#include "snn/batch.h"
#include "snn/config.h"
#include "snn/params.h"

namespace casrl::snn {

template <class S>
class ActorNet {
 public:
  virtual ~ActorNet() = default;
  virtual std::string encoder() const = 0;
  virtual int n_actions() const = 0;
  virtual ParamSet<S>& params() = 0;
  virtual const ParamSet<S>& params() const = 0;
  virtual void init(SplitMix64& rng) { params().init_default(rng); }
  // Training forward (caches for backward): logits [B, K].
  virtual void forward(const Batch<S>& batch, std::vector<S>& logits) = 0;
  // Accumulates parameter gradients of the last forward given dL/dlogits [B, K].
  virtual void backward(const std::vector<S>& dlogits) = 0;
  // Spike counts of the last forward (empty for DNN actors).
  virtual std::vector<LayerSpikes> spike_counts() const { return {}; }
  // Acting without gradients (may use a fast path; the default is the training forward).
  virtual void act_logits(const Batch<S>& batch, std::vector<S>& logits) { forward(batch, logits); }
  // Call after the parameters changed (optimiser step, load), so a fast path can refresh its copy.
  virtual void params_changed() {}
};

template <class S>
class ValueNet {
 public:
  virtual ~ValueNet() = default;
  virtual std::string kind() const = 0;
  virtual ParamSet<S>& params() = 0;
  virtual const ParamSet<S>& params() const = 0;
  virtual void init(SplitMix64& rng) { params().init_default(rng); }
  virtual void forward(const Batch<S>& batch, std::vector<S>& value) = 0;  // [B]
  virtual void backward(const std::vector<S>& dvalue) = 0;
};

// Encoders: "spikegtr_atf" (CASRL, spec §6.2); the ablations of §6.7 "spikegtr_mean", "atf_only", "spike_lstm",
// "gtr_dnn" (GTrMeanActor at the reference's widths) and "gtr_dnn_wide" (at the SNN's widths), see ablation_actors.h.
std::vector<std::string> actor_encoders();
template <class S>
std::unique_ptr<ActorNet<S>> make_actor(const std::string& encoder, const ActorConfig& cfg);

// Critics: "gtr_mean" and "lstm" (spec §6.6; lstm_critic.h).
std::vector<std::string> critic_kinds();
template <class S>
std::unique_ptr<ValueNet<S>> make_critic(const std::string& kind, const CriticConfig& cfg);

}  // namespace casrl::snn
