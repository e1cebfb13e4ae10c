#include "snn/net.h"

#include "core/error.h"
#include "snn/critic.h"
#include "snn/fast_actor.h"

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

std::vector<std::string> actor_encoders() { return {"spikegtr_atf"}; }
std::vector<std::string> critic_kinds() { return {"gtr_mean"}; }

template <class S>
std::unique_ptr<ActorNet<S>> make_actor(const std::string& encoder, const ActorConfig& cfg) {
  validate(cfg);
  if (encoder == "spikegtr_atf") return std::make_unique<SpikeGtrAtfActor<S>>(cfg);
  throw UsageError("unknown actor encoder '" + encoder + "' (expected one of: " + join(actor_encoders()) + ")");
}

template <class S>
std::unique_ptr<ValueNet<S>> make_critic(const std::string& kind, const CriticConfig& cfg) {
  validate(cfg);
  if (kind == "gtr_mean") return std::make_unique<GtrMeanCritic<S>>(cfg);
  throw UsageError("unknown critic '" + kind + "' (expected one of: " + join(critic_kinds()) + ")");
}

template std::unique_ptr<ActorNet<float>> make_actor<float>(const std::string&, const ActorConfig&);
template std::unique_ptr<ActorNet<double>> make_actor<double>(const std::string&, const ActorConfig&);
template std::unique_ptr<ValueNet<float>> make_critic<float>(const std::string&, const CriticConfig&);
template std::unique_ptr<ValueNet<double>> make_critic<double>(const std::string&, const CriticConfig&);

}  // namespace casrl::snn
