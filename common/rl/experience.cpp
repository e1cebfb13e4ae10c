#include "rl/experience.h"

namespace casrl::rl {

void InProcessWeights::publish(std::int64_t version, const snn::ParamSet<float>& actor,
                               const snn::ParamSet<float>& critic) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!latest_) latest_.emplace();
  latest_->version = version;
  latest_->actor = actor;
  latest_->critic = critic;
}

bool InProcessWeights::fetch(std::int64_t have_version, Weights& into) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!latest_ || latest_->version <= have_version) return false;
  into.version = latest_->version;
  if (into.actor.size() == 0) {
    into.actor = latest_->actor;
    into.critic = latest_->critic;
  } else {
    into.actor.copy_values_from(latest_->actor);
    into.critic.copy_values_from(latest_->critic);
  }
  return true;
}

std::int64_t InProcessWeights::version() const {
  std::lock_guard<std::mutex> lock(mu_);
  return latest_ ? latest_->version : -1;
}

void ReplayMemory::push(Transition&& t) {
  data_.push_back(std::move(t));
  while (data_.size() > capacity_) {
    data_.pop_front();
    ++dropped_;
  }
}

void ReplayMemory::push(Segment&& segment) {
  for (Transition& t : segment.steps) push(std::move(t));
}

void compute_gae(std::vector<Transition>& steps, float bootstrap, double gamma, double lambda) {
  double next_value = static_cast<double>(bootstrap);
  double adv = 0.0;
  for (std::size_t k = steps.size(); k-- > 0;) {
    Transition& t = steps[k];
    const double delta = static_cast<double>(t.reward) + gamma * next_value - static_cast<double>(t.value);
    adv = delta + gamma * lambda * adv;
    t.adv = static_cast<float>(adv);
    t.ret = static_cast<float>(adv + static_cast<double>(t.value));
    next_value = static_cast<double>(t.value);
  }
}

}  // namespace casrl::rl
