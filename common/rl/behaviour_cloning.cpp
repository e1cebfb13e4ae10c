#include "rl/behaviour_cloning.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "config/config.h"
#include "core/error.h"
#include "sim/baseline_policies.h"
#include "sim/observation.h"
#include "sim/scenario.h"
#include "sim/world.h"
#include "snn/ppo.h"

namespace casrl::rl {

namespace {

// The first key of every behaviour-cloning stream ("bc"): no worker id or other run stream starts with it.
constexpr std::uint64_t kBcStream = 0x6263;
constexpr std::uint64_t kShuffleKey = 3;  // after the DemoSplit values

constexpr double kMaxTurnRad = 0.5235987755982988;  // pi/6: the largest heading change of an action (spec §4)

std::size_t uz(std::int64_t v) { return static_cast<std::size_t>(v); }

// Copies samples idx[b0, b1) of `d` into `batch`, `labels` and `returns`.
void gather(const Demonstrations& d, const std::vector<std::size_t>& idx, std::size_t b0, std::size_t b1,
            snn::Batch<float>& batch, std::vector<int>& labels, std::vector<float>& returns) {
  batch.clear();
  labels.clear();
  returns.clear();
  for (std::size_t k = b0; k < b1; ++k) {
    const auto s = static_cast<int>(idx[k]);
    batch.add(d.inputs.host.data() + idx[k] * snn::kHostDim, d.inputs.lengths[idx[k]], d.inputs.rows(s));
    labels.push_back(d.labels[idx[k]]);
    returns.push_back(d.returns[idx[k]]);
  }
}

}  // namespace

int nearest_action(const sim::Action& a, double pref_speed_mps) {
  const double f = pref_speed_mps > 0 ? std::clamp(a.speed_mps / pref_speed_mps, 0.0, 1.0) : 0.0;
  const double h = std::clamp(a.dheading_rad, -kMaxTurnRad, kMaxTurnRad);
  int best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (int id = 0; id < sim::kNumActions; ++id) {
    const auto& c = sim::kActionTable[static_cast<std::size_t>(id)];
    const double dx = f * std::cos(h) - c.speed_fraction * std::cos(c.dheading_rad);
    const double dy = f * std::sin(h) - c.speed_fraction * std::sin(c.dheading_rad);
    // The heading term is small: it only separates actions of equal velocity (the three zero-speed turns).
    const double dh = (h - c.dheading_rad) / kMaxTurnRad;
    const double d = dx * dx + dy * dy + 1e-3 * dh * dh;
    if (d < best_d) {
      best_d = d;
      best = id;
    }
  }
  return best;
}

Demonstrations collect_orca_demonstrations(const config::TrainConfig& cfg, int max_agents, std::int64_t samples,
                                           std::uint64_t seed, DemoSplit split) {
  if (samples <= 0) throw UsageError("behaviour cloning needs a positive number of samples, got " + std::to_string(samples));
  if (max_agents < 2) throw UsageError("behaviour cloning needs scenarios of at least 2 agents");
  const sim::ScenarioConfig scenario = config::scenario_config(cfg, max_agents);
  const sim::WorldConfig world_cfg = config::world_config(cfg);
  const double gamma = cfg.ppo().gamma();
  const double omega_g = config::schedule_at(cfg.ppo().omega_g(), 1);
  const int max_others = max_agents - 1;
  const auto orca = sim::make_orca_policy();
  sim::NonCooperativePolicy noncoop;
  sim::StaticPolicy still;
  Demonstrations d;
  sim::RawObservation raw;
  std::vector<sim::Action> actions;
  std::vector<int> ids;
  for (std::int64_t ep = 0; static_cast<std::int64_t>(d.labels.size()) < samples; ++ep) {
    SplitMix64 rng = make_stream(seed, {kBcStream, static_cast<std::uint64_t>(split), static_cast<std::uint64_t>(ep)});
    const sim::Scenario sc = sim::generate_training_scenario(scenario, rng);
    sim::World w(world_cfg);
    w.reset(sc.agents);
    orca->reset(w);
    const int n = w.num_agents();
    // Per agent: its samples' indices and the reward each step earned.
    std::vector<std::vector<std::pair<std::size_t, double>>> traj(static_cast<std::size_t>(n));
    std::vector<std::size_t> recorded;
    while (!w.game_over()) {
      actions.assign(static_cast<std::size_t>(n), sim::Action{});
      ids.clear();
      for (int i = 0; i < n; ++i) {
        const auto role = sc.roles[static_cast<std::size_t>(i)];
        if (w.agent(i).done) continue;  // a finished agent no longer acts
        if (role == sim::AgentRole::kLearning || role == sim::AgentRole::kGreedy) ids.push_back(i);
      }
      std::vector<sim::Action> orca_actions(ids.size());
      orca->decide(w, ids, orca_actions);
      for (std::size_t k = 0; k < ids.size(); ++k) actions[static_cast<std::size_t>(ids[k])] = orca_actions[k];
      recorded.clear();
      for (int i = 0; i < n; ++i) {
        const auto role = sc.roles[static_cast<std::size_t>(i)];
        if (w.agent(i).done) continue;
        if (role == sim::AgentRole::kStatic || role == sim::AgentRole::kNonCooperative) {
          sim::Policy& p = role == sim::AgentRole::kStatic ? static_cast<sim::Policy&>(still)
                                                            : static_cast<sim::Policy&>(noncoop);
          p.decide(w, std::span<const int>(&i, 1), std::span<sim::Action>(&actions[static_cast<std::size_t>(i)], 1));
          continue;
        }
        if (role != sim::AgentRole::kLearning) continue;
        sim::observe(w, i, max_others, raw);
        const auto slot = d.inputs.add(raw.num_others);
        sim::normalize(raw, sim::NormPrecision::kTrain, slot.host, slot.other);
        d.labels.push_back(nearest_action(actions[static_cast<std::size_t>(i)], w.agent(i).pref_speed_mps));
        d.returns.push_back(0.0f);
        traj[static_cast<std::size_t>(i)].emplace_back(d.labels.size() - 1, 0.0);
        recorded.push_back(static_cast<std::size_t>(i));
      }
      w.step(actions, omega_g);
      for (const std::size_t i : recorded) traj[i].back().second = w.rewards()[i];
    }
    // Discounted returns of every agent's episode (its end is terminal: goal, collision or timeout).
    for (const auto& t : traj) {
      double g = 0;
      for (std::size_t k = t.size(); k-- > 0;) {
        g = t[k].second + gamma * g;
        d.returns[t[k].first] = static_cast<float>(g);
      }
    }
    ++d.episodes;
  }
  return d;
}

SplitMix64 bc_shuffle_stream(std::uint64_t seed) { return make_stream(seed, {kBcStream, kShuffleKey}); }

std::pair<double, double> bc_scores(snn::ActorNet<float>& actor, snn::ValueNet<float>& critic, const Demonstrations& d) {
  const std::size_t n = d.labels.size();
  if (n == 0) return {0.0, 0.0};
  std::vector<std::size_t> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  snn::Batch<float> batch;
  std::vector<int> labels;
  std::vector<float> returns, logits, value;
  const int K = actor.n_actions();
  double agree = 0, se = 0;
  for (std::size_t b0 = 0; b0 < n; b0 += 4096) {
    const std::size_t b1 = std::min(n, b0 + 4096);
    gather(d, idx, b0, b1, batch, labels, returns);
    actor.act_logits(batch, logits);
    critic.forward(batch, value);
    for (std::size_t r = 0; r < labels.size(); ++r) {
      agree += snn::argmax(logits.data() + r * static_cast<std::size_t>(K), K) == labels[r] ? 1.0 : 0.0;
      const double e = static_cast<double>(value[r]) - static_cast<double>(returns[r]);
      se += e * e;
    }
  }
  return {agree / static_cast<double>(n), se / static_cast<double>(n)};
}

std::vector<BcEpochStats> behaviour_clone(snn::ActorNet<float>& actor, snn::ValueNet<float>& critic,
                                          const Demonstrations& train, const Demonstrations& held_out,
                                          const BcOptions& opt, SplitMix64& rng,
                                          const std::function<void(const BcEpochStats&)>& on_epoch) {
  if (opt.epochs < 1 || opt.minibatch < 1 || !(opt.lr > 0)) {
    throw UsageError("behaviour cloning needs epochs >= 1, minibatch >= 1 and lr > 0");
  }
  const std::size_t n = train.labels.size();
  if (n == 0) throw UsageError("behaviour cloning: no training demonstrations");
  snn::Adam<float> actor_adam(opt.lr), critic_adam(opt.lr);
  const std::vector<snn::ParamSet<float>*> actor_set{&actor.params()}, critic_set{&critic.params()};
  const int K = actor.n_actions();
  std::vector<std::size_t> idx(n);
  snn::Batch<float> batch;
  std::vector<int> labels;
  std::vector<float> returns, logits, value, dlogits, dvalue;
  std::vector<BcEpochStats> out;
  for (int epoch = 1; epoch <= opt.epochs; ++epoch) {
    std::iota(idx.begin(), idx.end(), 0);
    for (std::size_t i = n; i > 1; --i) {
      std::swap(idx[i - 1], idx[uz(rng.uniform_int(0, static_cast<std::int64_t>(i) - 1))]);
    }
    BcEpochStats st;
    st.epoch = epoch;
    int steps = 0;
    for (std::size_t b0 = 0; b0 < n; b0 += static_cast<std::size_t>(opt.minibatch)) {
      const std::size_t b1 = std::min(n, b0 + static_cast<std::size_t>(opt.minibatch));
      gather(train, idx, b0, b1, batch, labels, returns);
      const auto B = static_cast<float>(labels.size());
      // Actor: cross-entropy of the label, d/dlogits = softmax - onehot.
      actor.forward(batch, logits);
      const std::vector<float> lp = snn::log_softmax(logits, K);
      dlogits.resize(logits.size());
      double ce = 0;
      for (std::size_t r = 0; r < labels.size(); ++r) {
        const std::size_t row = r * static_cast<std::size_t>(K);
        ce -= static_cast<double>(lp[row + static_cast<std::size_t>(labels[r])]);
        for (int k = 0; k < K; ++k) {
          const float p = std::exp(lp[row + static_cast<std::size_t>(k)]);
          dlogits[row + static_cast<std::size_t>(k)] = (p - (k == labels[r] ? 1.0F : 0.0F)) / B;
        }
      }
      actor.params().zero_grad();
      actor.backward(dlogits);
      snn::clip_grad_norm(actor_set, 1.0);
      actor_adam.step(actor_set);
      actor.params_changed();
      // Critic: squared error of the return.
      critic.forward(batch, value);
      dvalue.resize(value.size());
      double se = 0;
      for (std::size_t r = 0; r < value.size(); ++r) {
        const float e = value[r] - returns[r];
        se += static_cast<double>(e) * static_cast<double>(e);
        dvalue[r] = static_cast<float>(opt.value_coef) * 2.0F * e / B;
      }
      critic.params().zero_grad();
      critic.backward(dvalue);
      snn::clip_grad_norm(critic_set, 1.0);
      critic_adam.step(critic_set);
      st.train_loss += ce / static_cast<double>(labels.size());
      st.value_mse += se / static_cast<double>(labels.size());
      ++steps;
      if (opt.progress != nullptr) opt.progress->tick(static_cast<std::int64_t>(labels.size()));
      if (opt.stop != nullptr && opt.stop->load()) return out;
    }
    st.train_loss /= steps;
    st.value_mse /= steps;
    std::tie(st.held_out_agreement, st.held_out_value_mse) = bc_scores(actor, critic, held_out);
    if (on_epoch) on_epoch(st);
    out.push_back(st);
  }
  return out;
}

}  // namespace casrl::rl
