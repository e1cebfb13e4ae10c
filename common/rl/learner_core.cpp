#include "rl/learner_core.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <ctime>

#include <algorithm>

#include "config/checkpoint.h"
#include "config/config.h"

namespace casrl::rl {

namespace {
constexpr std::uint64_t kInitStream = 11;
constexpr std::uint64_t kLearnerStream = 12;

std::uint64_t fnv1a(const std::string& bytes) {
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}
}  // namespace

PpoParams ppo_params(const config::TrainConfig& c) {
  PpoParams p;
  p.epochs = c.ppo().epochs();
  p.minibatch_size = c.ppo().minibatch_size();
  p.clip = c.ppo().clip();
  p.value_coef = c.ppo().value_coef();
  p.max_grad_norm = c.ppo().max_grad_norm();
  p.adam_beta1 = c.ppo().adam_beta1();
  p.adam_beta2 = c.ppo().adam_beta2();
  p.adam_eps = c.ppo().adam_eps();
  return p;
}

RolloutConfig rollout_config(const config::TrainConfig& c, std::int64_t update, std::uint32_t worker_id) {
  RolloutConfig r;
  r.num_envs = c.ppo().num_envs();
  r.t_train = c.ppo().t_train();
  r.gamma = c.ppo().gamma();
  r.gae_lambda = c.ppo().gae_lambda();
  r.world = config::world_config(c);
  const int max_agents = config::max_agents_at(c, update);
  r.scenario = config::scenario_config(c, max_agents);
  r.max_others = max_agents - 1;
  r.seed = c.seed();
  r.worker_id = worker_id;
  return r;
}

std::uint64_t net_hash(const config::TrainConfig& c) {
  std::string bytes;
  c.actor().SerializeToString(&bytes);
  std::string critic;
  c.critic().SerializeToString(&critic);
  return fnv1a(bytes + "|" + critic);
}

LearnerCore::LearnerCore(const config::TrainConfig& cfg) : cfg_(cfg) {
  actor_ = snn::make_actor<float>(cfg_.actor().encoder(), config::actor_config(cfg_));
  critic_ = snn::make_critic<float>(cfg_.critic().kind(), config::critic_config(cfg_));
  SplitMix64 init = make_stream(cfg_.seed(), {kInitStream});
  actor_->init(init);
  critic_->init(init);
  actor_->params_changed();
  learner_ = std::make_unique<Learner>(*actor_, *critic_, ppo_params(cfg_), std::max(1, cfg_.threads()),
                                       cfg_.actor().encoder(), config::actor_config(cfg_), cfg_.critic().kind(),
                                       config::critic_config(cfg_));
  rng_ = make_stream(cfg_.seed(), {kLearnerStream});
}

LearnerCore::~LearnerCore() = default;

UpdateStats LearnerCore::update(const ReplayMemory& memory, std::int64_t u) {
  const UpdateRates rates{config::schedule_at(cfg_.ppo().lr(), u), config::schedule_at(cfg_.ppo().entropy(), u)};
  return learner_->update(memory, rates, rng_);
}

void LearnerCore::save(config::Checkpoint& ck) const {
  config::pack_params(actor_->params(), ck.mutable_actor());
  config::pack_params(critic_->params(), ck.mutable_critic());
  auto* adam = ck.mutable_adam();
  adam->set_step(learner_->adam().steps());
  const auto& m = learner_->adam().first_moments();
  const auto& v = learner_->adam().second_moments();
  for (std::size_t i = 0; i < m.size(); ++i) {
    const std::vector<int> shape = {static_cast<int>(m[i].size())};
    config::fill_blob(*adam->add_m(), fmt::format("m{}", i), shape, m[i]);
    config::fill_blob(*adam->add_v(), fmt::format("v{}", i), shape, v[i]);
  }
  auto* rs = ck.add_streams();
  rs->set_name("learner");
  rs->set_state(rng_.state());
}

config::Checkpoint LearnerCore::checkpoint(std::int64_t update, const config::RunningStats& stats,
                                           double wall_time_s) const {
  config::Checkpoint ck;
  ck.set_schema_version(config::kCheckpointSchemaVersion);
  *ck.mutable_config() = cfg_;
  ck.set_update(update);
  save(ck);
  *ck.mutable_stats() = stats;
  ck.mutable_stats()->set_wall_time_s(wall_time_s);
  ck.set_created_unix_s(static_cast<std::int64_t>(std::time(nullptr)));
  return ck;
}

config::TrainConfig resume_config(const config::Checkpoint& ck, const config::TrainConfig& invoked,
                                  const std::string& source) {
  if (config::config_hash(ck.config()) != config::config_hash(invoked)) {
    // Name what is ignored: a --set meant for an A/B arm must not pass unnoticed.
    spdlog::warn("resuming with the configuration stored in {}; the command line's differs and is ignored "
                 "(--resume keeps the stored method; --init-from starts a new run with a new one): {}",
                 source, config::method_difference(ck.config(), invoked));
  }
  config::TrainConfig c = ck.config();
  // Run-length settings may change on resume; the method may not.
  c.set_updates(invoked.updates());
  c.set_checkpoint_every(invoked.checkpoint_every());
  c.set_threads(invoked.threads());
  return c;
}

void LearnerCore::restore(const config::Checkpoint& ck, const std::string& source) {
  config::unpack_params(ck.actor(), actor_->params(), source + " actor");
  config::unpack_params(ck.critic(), critic_->params(), source + " critic");
  std::vector<std::vector<float>> m, v;
  for (int i = 0; i < ck.adam().m_size(); ++i) {
    m.push_back(config::blob_values(ck.adam().m(i), source + " adam"));
    v.push_back(config::blob_values(ck.adam().v(i), source + " adam"));
  }
  learner_->adam().set_state(ck.adam().step(), std::move(m), std::move(v));
  for (const auto& s : ck.streams()) {
    if (s.name() == "learner") rng_.set_state(s.state());
  }
  actor_->params_changed();
}

}  // namespace casrl::rl
