#include "rl/rollout.h"

#include <cmath>
#include <cstring>

#include "core/error.h"
#include "snn/config.h"
#include "snn/ppo.h"

namespace casrl::rl {

namespace {

constexpr std::uint64_t kScenarioStream = 1;
constexpr std::uint64_t kActionStream = 2;

// Tiny binary writer/reader for the rollout state blob.
struct Writer {
  std::string s;
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    s.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  template <class T>
  void put_vec(const std::vector<T>& v) {
    put<std::uint64_t>(v.size());
    if (!v.empty()) s.append(reinterpret_cast<const char*>(v.data()), sizeof(T) * v.size());
  }
};
struct Reader {
  const std::string& s;
  std::size_t pos = 0;
  template <class T>
  T get() {
    if (pos + sizeof(T) > s.size()) throw InputError("rollout state is truncated");
    T v;
    std::memcpy(&v, s.data() + pos, sizeof(T));
    pos += sizeof(T);
    return v;
  }
  template <class T>
  std::vector<T> get_vec() {
    const auto n = get<std::uint64_t>();
    if (n > (s.size() - pos) / std::max<std::size_t>(1, sizeof(T))) throw InputError("rollout state is corrupt");
    std::vector<T> v(n);
    if (n > 0) std::memcpy(v.data(), s.data() + pos, sizeof(T) * n);
    pos += sizeof(T) * n;
    return v;
  }
};

}  // namespace

void EpisodeStats::add(const EpisodeStats& o) {
  agent_episodes += o.agent_episodes;
  goals += o.goals;
  collisions += o.collisions;
  timeouts += o.timeouts;
  env_episodes += o.env_episodes;
  reward_sum += o.reward_sum;
  steps += o.steps;
}

RolloutCore::RolloutCore(const RolloutConfig& cfg, snn::ActorNet<float>& actor, snn::ValueNet<float>& critic)
    : cfg_(cfg), actor_(actor), critic_(critic) {
  if (cfg_.num_envs < 1) throw UsageError("rollout needs at least one environment");
  envs_.reserve(static_cast<std::size_t>(cfg_.num_envs));
  for (int e = 0; e < cfg_.num_envs; ++e) {
    Env env{sim::World(cfg_.world), {}, false, {}, 0,
            make_stream(cfg_.seed, {cfg_.worker_id, static_cast<std::uint64_t>(e), kActionStream})};
    envs_.push_back(std::move(env));
    reset_env(static_cast<std::size_t>(e));
  }
}

void RolloutCore::set_seed(std::uint64_t seed) {
  cfg_.seed = seed;
  for (std::size_t e = 0; e < envs_.size(); ++e) {
    envs_[e].action_rng = make_stream(cfg_.seed, {cfg_.worker_id, static_cast<std::uint64_t>(e), kActionStream});
  }
}

void RolloutCore::reset_env(std::size_t e) {
  Env& env = envs_[e];
  // A fresh, reproducible scenario per (seed, worker, env, episode).
  SplitMix64 rng = make_stream(cfg_.seed, {cfg_.worker_id, e, kScenarioStream, static_cast<std::uint64_t>(env.episode)});
  sim::Scenario sc = sim::generate_training_scenario(cfg_.scenario, rng);
  env.world = sim::World(cfg_.world);
  env.world.reset(sc.agents);
  env.roles = sc.roles;
  env.greedy_learning = sc.greedy_learning;
  env.buffers.assign(sc.agents.size(), AgentBuffer{});
  ++env.episode;
}

void RolloutCore::flush_segment(std::size_t e, std::size_t a, float bootstrap, bool terminal, ExperienceSink& sink) {
  AgentBuffer& buf = envs_[e].buffers[a];
  if (buf.steps.empty()) return;
  compute_gae(buf.steps, bootstrap, cfg_.gamma, cfg_.gae_lambda);
  Segment seg;
  seg.worker_id = cfg_.worker_id;
  seg.env = static_cast<std::uint32_t>(e);
  seg.agent = static_cast<std::uint32_t>(a);
  seg.terminal = terminal;
  seg.steps = std::move(buf.steps);
  buf.steps.clear();
  sink.push(std::move(seg));
}

int RolloutCore::step(ExperienceSink& sink, double omega_g, std::int64_t policy_version) {
  // 1. One batched forward over every agent of the shared policy that is not done: learning agents sample and
  //    are recorded, greedy ones take the arg-max and are not. In a greedy-learning episode the learning agents
  //    take the arg-max too and are recorded with its log-probability.
  batch_.clear();
  who_.clear();
  reused_.clear();
  bool any_reused = false;
  for (std::size_t e = 0; e < envs_.size(); ++e) {
    const sim::World& w = envs_[e].world;
    for (int i = 0; i < w.num_agents(); ++i) {
      const auto role = envs_[e].roles[static_cast<std::size_t>(i)];
      if ((role != sim::AgentRole::kLearning && role != sim::AgentRole::kGreedy) || w.agent(i).done) continue;
      NextInput& next = envs_[e].buffers[static_cast<std::size_t>(i)].next;
      const bool reuse = next.valid && next.policy_version == policy_version && next.max_others == cfg_.max_others;
      next.valid = false;
      const int n = reuse ? static_cast<int>(next.rows.size() / snn::kOtherDim) : -1;
      if (!reuse) sim::observe(w, i, cfg_.max_others, raw_);
      const auto slot = batch_.add(reuse ? n : raw_.num_others);
      if (reuse) {
        std::copy(next.host.begin(), next.host.end(), slot.host.begin());
        std::copy(next.rows.begin(), next.rows.end(), slot.other.begin());
      } else {
        sim::normalize(raw_, sim::NormPrecision::kTrain, slot.host, slot.other);
      }
      reused_.push_back(reuse ? 1 : 0);
      any_reused = any_reused || reuse;
      reused_inputs_ += reuse ? 1 : 0;
      who_.emplace_back(e, static_cast<std::size_t>(i));
      if (role == sim::AgentRole::kGreedy) continue;
      Transition t;
      std::copy(slot.host.begin(), slot.host.end(), t.host.begin());
      t.n = batch_.lengths.back();
      t.other.assign(slot.other.begin(), slot.other.end());
      t.policy_version = policy_version;
      envs_[e].buffers[static_cast<std::size_t>(i)].steps.push_back(std::move(t));
    }
  }
  std::vector<std::vector<sim::Action>> actions(envs_.size());
  for (std::size_t e = 0; e < envs_.size(); ++e) actions[e].assign(envs_[e].world.agents().size(), sim::Action{});
  if (batch_.B > 0) {
    actor_.act_logits(batch_, logits_);
    evaluate_values(any_reused);
    const int k = actor_.n_actions();
    const std::vector<float> logp = snn::log_softmax(logits_, k);
    const std::vector<float> probs = snn::softmax(logits_, k);
    for (std::size_t r = 0; r < who_.size(); ++r) {
      const auto [e, i] = who_[r];
      Env& env = envs_[e];
      const double v_pref = env.world.agent(static_cast<int>(i)).pref_speed_mps;
      if (env.roles[i] == sim::AgentRole::kGreedy) {
        actions[e][i] = sim::action_from_id(snn::argmax(&logits_[r * static_cast<std::size_t>(k)], k), v_pref);
        continue;
      }
      const int a = env.greedy_learning ? snn::argmax(&logits_[r * static_cast<std::size_t>(k)], k)
                                        : snn::sample_categorical(&probs[r * static_cast<std::size_t>(k)], k, env.action_rng);
      Transition& t = env.buffers[i].steps.back();
      t.action = a;
      t.logp = logp[r * static_cast<std::size_t>(k) + static_cast<std::size_t>(a)];
      t.value = values_[r];
      actions[e][i] = sim::action_from_id(a, v_pref);
    }
  }
  // 2. Scripted agents decide from the same old state; 3. every environment commits its step.
  int pushed = 0;
  std::vector<std::pair<std::size_t, std::size_t>> need_bootstrap;
  for (std::size_t e = 0; e < envs_.size(); ++e) {
    Env& env = envs_[e];
    sim::World& w = env.world;
    for (int i = 0; i < w.num_agents(); ++i) {
      const auto role = env.roles[static_cast<std::size_t>(i)];
      if (w.agent(i).done || role == sim::AgentRole::kLearning || role == sim::AgentRole::kGreedy) continue;
      sim::Policy& p = role == sim::AgentRole::kStatic ? static_cast<sim::Policy&>(static_)
                                                        : static_cast<sim::Policy&>(noncoop_);
      p.decide(w, std::span<const int>(&i, 1), std::span<sim::Action>(&actions[e][static_cast<std::size_t>(i)], 1));
    }
    std::vector<char> acted(static_cast<std::size_t>(w.num_agents()), 0);
    for (int i = 0; i < w.num_agents(); ++i) {
      acted[static_cast<std::size_t>(i)] =
          env.roles[static_cast<std::size_t>(i)] == sim::AgentRole::kLearning && !w.agent(i).done;
    }
    w.step(actions[e], omega_g);
    // 4. Rewards, segment ends and bootstrapping.
    for (int i = 0; i < w.num_agents(); ++i) {
      if (!acted[static_cast<std::size_t>(i)]) continue;
      AgentBuffer& buf = env.buffers[static_cast<std::size_t>(i)];
      const auto reward = static_cast<float>(w.rewards()[static_cast<std::size_t>(i)]);
      buf.steps.back().reward = reward;
      buf.episode_reward += static_cast<double>(reward);
      ++stats_.steps;
      const sim::Agent& ag = w.agent(i);
      if (ag.done) {
        // Goal, collision or timeout: terminal, bootstrap 0.
        pushed += static_cast<int>(buf.steps.size());
        flush_segment(e, static_cast<std::size_t>(i), 0.0f, true, sink);
        buf.finished = true;
        ++stats_.agent_episodes;
        stats_.reward_sum += buf.episode_reward;
        if (ag.at_goal) {
          ++stats_.goals;
        } else if (ag.in_collision) {
          ++stats_.collisions;
        } else {
          ++stats_.timeouts;
        }
      } else if (static_cast<int>(buf.steps.size()) >= cfg_.t_train) {
        need_bootstrap.emplace_back(e, static_cast<std::size_t>(i));
      }
    }
  }
  // Segments cut by length bootstrap from V(s') (one batched critic forward); the episode continues.
  if (!need_bootstrap.empty()) {
    batch_.clear();
    for (const auto& [e, i] : need_bootstrap) {
      sim::observe(envs_[e].world, static_cast<int>(i), cfg_.max_others, raw_);
      const auto slot = batch_.add(raw_.num_others);
      sim::normalize(raw_, sim::NormPrecision::kTrain, slot.host, slot.other);
    }
    critic_.forward(batch_, values_);
    for (std::size_t r = 0; r < need_bootstrap.size(); ++r) {
      const auto [e, i] = need_bootstrap[r];
      pushed += static_cast<int>(envs_[e].buffers[i].steps.size());
      flush_segment(e, i, values_[r], false, sink);
      NextInput& next = envs_[e].buffers[i].next;
      const int b = static_cast<int>(r);
      next.valid = true;
      next.policy_version = policy_version;
      next.max_others = cfg_.max_others;
      std::copy(batch_.host.begin() + snn::kHostDim * b, batch_.host.begin() + snn::kHostDim * (b + 1),
                next.host.begin());
      next.rows.assign(batch_.rows(b), batch_.rows(b) + static_cast<std::ptrdiff_t>(batch_.lengths[r]) * snn::kOtherDim);
      next.value = values_[r];
    }
  }
  for (std::size_t e = 0; e < envs_.size(); ++e) {
    if (envs_[e].world.game_over()) {
      ++stats_.env_episodes;
      reset_env(e);
    }
  }
  return pushed;
}

void RolloutCore::evaluate_values(bool any_reused) {
  if (!any_reused) {
    critic_.forward(batch_, values_);
    return;
  }
  // Rows whose value is known already are left out of the critic's batch.
  critic_batch_.clear();
  for (int r = 0; r < batch_.B; ++r) {
    if (reused_[static_cast<std::size_t>(r)] == 0) {
      critic_batch_.add(batch_.host.data() + snn::kHostDim * r, batch_.lengths[static_cast<std::size_t>(r)],
                        batch_.rows(r));
    }
  }
  if (critic_batch_.B > 0) critic_.forward(critic_batch_, critic_values_);
  values_.resize(static_cast<std::size_t>(batch_.B));
  std::size_t c = 0;
  for (std::size_t r = 0; r < values_.size(); ++r) {
    const auto [e, i] = who_[r];
    values_[r] = reused_[r] != 0 ? envs_[e].buffers[i].next.value : critic_values_[c++];
  }
}

EpisodeStats RolloutCore::take_stats() {
  EpisodeStats s = stats_;
  stats_ = EpisodeStats{};
  return s;
}

std::string RolloutCore::save_state() const {
  Writer w;
  w.put<std::uint32_t>(0x52534C54);  // "TLSR"
  w.put<std::uint64_t>(envs_.size());
  for (const Env& env : envs_) {
    w.put_vec(env.world.agents());
    w.put<std::int64_t>(env.world.steps());
    w.put<std::uint8_t>(env.world.game_over() ? 1 : 0);
    w.put_vec(env.roles);
    w.put<std::int64_t>(env.episode);
    w.put<std::uint64_t>(env.action_rng.state());
    w.put<std::uint64_t>(env.buffers.size());
    for (const AgentBuffer& b : env.buffers) {
      w.put<double>(b.episode_reward);
      w.put<std::uint8_t>(b.finished ? 1 : 0);
      w.put<std::uint64_t>(b.steps.size());
      for (const Transition& t : b.steps) {
        w.put(t.host);
        w.put(t.n);
        w.put_vec(t.other);
        w.put(t.action);
        w.put(t.logp);
        w.put(t.value);
        w.put(t.reward);
        w.put(t.policy_version);
      }
    }
  }
  // Appended after the environments, so that a state written before greedy-learning episodes existed still loads.
  w.put<std::uint32_t>(0x4E524C47);  // "GLRN"
  for (const Env& env : envs_) w.put<std::uint8_t>(env.greedy_learning ? 1 : 0);
  return w.s;
}

void RolloutCore::load_state(const std::string& blob) {
  Reader r{blob};
  if (r.get<std::uint32_t>() != 0x52534C54) throw InputError("rollout state: bad magic");
  const auto n_envs = r.get<std::uint64_t>();
  if (n_envs != envs_.size()) {
    throw InputError("rollout state holds " + std::to_string(n_envs) + " environments, the configuration has " +
                     std::to_string(envs_.size()));
  }
  for (Env& env : envs_) {
    auto agents = r.get_vec<sim::Agent>();
    const auto steps = r.get<std::int64_t>();
    const bool over = r.get<std::uint8_t>() != 0;
    env.world = sim::World(cfg_.world);
    env.world.restore(std::move(agents), steps, over);
    env.roles = r.get_vec<sim::AgentRole>();
    env.episode = r.get<std::int64_t>();
    env.action_rng.set_state(r.get<std::uint64_t>());
    env.buffers.assign(r.get<std::uint64_t>(), AgentBuffer{});
    for (AgentBuffer& b : env.buffers) {
      b.episode_reward = r.get<double>();
      b.finished = r.get<std::uint8_t>() != 0;
      b.steps.resize(r.get<std::uint64_t>());
      for (Transition& t : b.steps) {
        t.host = r.get<std::array<float, 4>>();
        t.n = r.get<int>();
        t.other = r.get_vec<float>();
        t.action = r.get<int>();
        t.logp = r.get<float>();
        t.value = r.get<float>();
        t.reward = r.get<float>();
        t.policy_version = r.get<std::int64_t>();
      }
    }
    if (env.roles.size() != env.world.agents().size() || env.buffers.size() != env.roles.size()) {
      throw InputError("rollout state is inconsistent");
    }
    for (const sim::AgentRole role : env.roles) {
      if (static_cast<unsigned>(role) > static_cast<unsigned>(sim::AgentRole::kGreedy)) {
        throw InputError("rollout state holds an unknown agent role " + std::to_string(static_cast<unsigned>(role)));
      }
    }
  }
  for (Env& env : envs_) env.greedy_learning = false;
  if (r.pos != blob.size()) {
    if (r.get<std::uint32_t>() != 0x4E524C47) throw InputError("rollout state: bad greedy-learning block");
    for (Env& env : envs_) env.greedy_learning = r.get<std::uint8_t>() != 0;
  }
  if (r.pos != blob.size()) throw InputError("rollout state has trailing bytes");
}

}  // namespace casrl::rl
