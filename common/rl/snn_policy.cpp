#include "rl/snn_policy.h"

#include <algorithm>

#include "config/config.h"
#include "snn/params.h"
#include "snn/ppo.h"

namespace casrl::rl {

SnnPolicy::SnnPolicy(snn::ActorNet<float>& actor, const SnnPolicyOptions& opt)
    : actor_(&actor), opt_(opt), rng_(opt.seed) {}

SnnPolicy::SnnPolicy(std::unique_ptr<snn::ActorNet<float>> actor, const SnnPolicyOptions& opt)
    : owned_(std::move(actor)), actor_(owned_.get()), opt_(opt), rng_(opt.seed) {}

std::uint64_t start_key(const sim::World& world) {
  std::uint64_t h = snn::fnv1a64(nullptr, 0);
  for (const sim::Agent& a : world.agents()) {
    const double v[] = {a.px, a.py, a.gx, a.gy, a.radius_m, a.pref_speed_mps};
    h = snn::fnv1a64(v, sizeof v, h);
  }
  return h;
}

void SnnPolicy::reset(const sim::World& world) {
  if (!opt_.greedy) rng_ = make_stream(opt_.seed, {start_key(world)});
  if (opt_.record_probabilities) last_probs_.assign(static_cast<std::size_t>(world.num_agents()), {});
}

const std::vector<float>& SnnPolicy::last_probabilities(int agent) const {
  static const std::vector<float> kNone;
  return opt_.record_probabilities && agent >= 0 && static_cast<std::size_t>(agent) < last_probs_.size()
             ? last_probs_[static_cast<std::size_t>(agent)]
             : kNone;
}

void SnnPolicy::decide(const sim::World& world, std::span<const int> agents, std::span<sim::Action> actions) {
  batch_.clear();
  const int max_others = opt_.max_others > 0 ? opt_.max_others : std::max(1, world.num_agents() - 1);
  for (int id : agents) {
    sim::observe(world, id, max_others, raw_);
    const auto slot = batch_.add(raw_.num_others);
    sim::normalize(raw_, opt_.norm, slot.host, slot.other);
  }
  actor_->act_logits(batch_, logits_);
  const int k = actor_->n_actions();
  std::vector<float> probs;
  if (!opt_.greedy || opt_.record_probabilities) probs = snn::softmax(logits_, k);
  for (std::size_t r = 0; r < agents.size(); ++r) {
    const float* row = &logits_[r * static_cast<std::size_t>(k)];
    const int a = opt_.greedy ? snn::argmax(row, k) : snn::sample_categorical(&probs[r * static_cast<std::size_t>(k)], k, rng_);
    actions[r] = sim::action_from_id(a, world.agent(agents[r]).pref_speed_mps);
    const auto id = static_cast<std::size_t>(agents[r]);
    if (opt_.record_probabilities && id < last_probs_.size()) {
      const auto* p = &probs[r * static_cast<std::size_t>(k)];
      last_probs_[id].assign(p, p + k);
    }
  }
}

std::unique_ptr<SnnPolicy> make_eval_policy(const snn::ActorNet<float>& actor, const config::TrainConfig& cfg,
                                            const SnnPolicyOptions& opt) {
  auto copy = snn::make_actor<float>(cfg.actor().encoder(), config::actor_config(cfg));
  copy->params().copy_values_from(actor.params());
  copy->params_changed();
  return std::make_unique<SnnPolicy>(std::move(copy), opt);
}

}  // namespace casrl::rl
