#include "snn/net.h"

#include "core/error.h"
#include "snn/ablation_actors.h"
#include "snn/critic.h"
#include "snn/fast_actor.h"
#include "snn/lstm_critic.h"

namespace casrl::snn {

namespace {

template <class S>
class SpikeGtrAtfActor final : public ActorNet<S> {
 public:
  explicit SpikeGtrAtfActor(const ActorConfig& cfg) : net_(cfg) {
    if constexpr (std::is_same_v<S, float>) fast_ = std::make_unique<FastActor>(cfg);
  }
  std::string encoder() const override { return "spikegtr_atf"; }
  int n_actions() const override { return net_.config().n_actions; }
  ParamSet<S>& params() override { return net_.params(); }
  const ParamSet<S>& params() const override { return net_.params(); }
  void forward(const Batch<S>& b, std::vector<S>& logits) override { net_.forward(b, logits); }
  void backward(const std::vector<S>& d) override { net_.backward(d); }
  std::vector<LayerSpikes> spike_counts() const override { return net_.spike_counts(); }
  void act_logits(const Batch<S>& b, std::vector<S>& logits) override {
    if constexpr (std::is_same_v<S, float>) {
      if (!fast_loaded_) params_changed();
      fast_->logits(b, logits);
    } else {
      net_.forward(b, logits);
    }
  }
  void params_changed() override {
    if constexpr (std::is_same_v<S, float>) {
      fast_->load(net_.params());
      fast_loaded_ = true;
    }
  }

 private:
  Actor<S> net_;
  std::unique_ptr<FastActor> fast_;
  bool fast_loaded_ = false;
};

template <class S>
class GtrMeanCritic final : public ValueNet<S> {
 public:
  explicit GtrMeanCritic(const CriticConfig& cfg) : net_(cfg) {}
  std::string kind() const override { return "gtr_mean"; }
  ParamSet<S>& params() override { return net_.params(); }
  const ParamSet<S>& params() const override { return net_.params(); }
  void forward(const Batch<S>& b, std::vector<S>& v) override { net_.forward(b, v); }
  void backward(const std::vector<S>& d) override { net_.backward(d); }

 private:
  Critic<S> net_;
};

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

}  // namespace

std::vector<std::string> actor_encoders() {
  return {"spikegtr_atf", "spikegtr_mean", "atf_only", "spike_lstm", "gtr_dnn", "gtr_dnn_wide"};
}
std::vector<std::string> critic_kinds() { return {"gtr_mean", "lstm"}; }

template <class S>
std::unique_ptr<ActorNet<S>> make_actor(const std::string& encoder, const ActorConfig& cfg) {
  validate(cfg);
  if (encoder == "spikegtr_atf") return std::make_unique<SpikeGtrAtfActor<S>>(cfg);
  if (encoder == "spikegtr_mean") return std::make_unique<SpikeGtrMeanActor<S>>(cfg);
  if (encoder == "atf_only") return std::make_unique<AtfOnlyActor<S>>(cfg);
  if (encoder == "spike_lstm") return std::make_unique<SpikeLstmActor<S>>(cfg);
  if (encoder == "gtr_dnn") return std::make_unique<GtrDnnActor<S>>(gtr_dnn_config(cfg), "gtr_dnn");
  if (encoder == "gtr_dnn_wide") return std::make_unique<GtrDnnActor<S>>(gtr_dnn_wide_config(cfg), "gtr_dnn_wide");
  throw UsageError("unknown actor encoder '" + encoder + "' (expected one of: " + join(actor_encoders()) + ")");
}

template <class S>
std::unique_ptr<ValueNet<S>> make_critic(const std::string& kind, const CriticConfig& cfg) {
  validate(cfg);
  if (kind == "gtr_mean") return std::make_unique<GtrMeanCritic<S>>(cfg);
  if (kind == "lstm") return std::make_unique<LstmCritic<S>>(lstm_critic_config(cfg));
  throw UsageError("unknown critic '" + kind + "' (expected one of: " + join(critic_kinds()) + ")");
}

template std::unique_ptr<ActorNet<float>> make_actor<float>(const std::string&, const ActorConfig&);
template std::unique_ptr<ActorNet<double>> make_actor<double>(const std::string&, const ActorConfig&);
template std::unique_ptr<ValueNet<float>> make_critic<float>(const std::string&, const CriticConfig&);
template std::unique_ptr<ValueNet<double>> make_critic<double>(const std::string&, const CriticConfig&);

}  // namespace casrl::snn
