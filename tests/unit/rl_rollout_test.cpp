// Rollout core (spec §7.2): segment lengths, bootstrapping at segment ends (V of the next observation) and at
// episode ends (0, timeouts included), episodes continuing across segments, reproducibility, exact state.
#include <catch2/catch.hpp>

#include <cmath>
#include <map>
#include <tuple>

#include "core/rng.h"
#include "rl/rollout.h"
#include "sim/observation.h"
#include "snn/ppo.h"
#include "snn/config.h"
#include "snn/net.h"
#include "../support/tiny_nets.h"

namespace rl = casrl::rl;
namespace snn = casrl::snn;
using casrl::testing::tiny_actor;
using casrl::testing::tiny_critic;

namespace {

struct Capture final : rl::ExperienceSink {
  std::vector<rl::Segment> segs;
  void push(rl::Segment&& s) override { segs.push_back(std::move(s)); }
};

struct Nets {
  std::unique_ptr<snn::ActorNet<float>> actor = snn::make_actor<float>("spikegtr_atf", tiny_actor());
  std::unique_ptr<snn::ValueNet<float>> critic = snn::make_critic<float>("gtr_mean", tiny_critic());
  Nets() {
    auto rng = casrl::make_stream(5, {});
    actor->init(rng);
    critic->init(rng);
    actor->params_changed();
  }
};

rl::RolloutConfig cfg(int t_train, double ratio) {
  rl::RolloutConfig c;
  c.num_envs = 3;
  c.t_train = t_train;
  c.world.max_time_ratio = ratio;
  c.scenario.max_agents = 3;
  c.max_others = 2;
  c.seed = 9;
  return c;
}

// Half the scenarios greedy-learning, so that both kinds come up within a few episodes.
rl::RolloutConfig greedy_learning_cfg(int t_train) {
  rl::RolloutConfig c = cfg(t_train, 2.5);
  c.scenario.greedy_learning_share = 0.5;
  return c;
}

}  // namespace

TEST_CASE("segments are cut at T_train and bootstrap from V of the next observation", "[rl][rollout]") {
  Nets nets;
  const rl::RolloutConfig c = cfg(4, 2.5);
  rl::RolloutCore core(c, *nets.actor, *nets.critic);
  Capture sink;
  for (int s = 0; s < 60; ++s) core.step(sink, 0.2, 0);
  // Consecutive segments of one (env, agent) within one episode.
  std::map<std::tuple<std::uint32_t, std::uint32_t>, std::vector<const rl::Segment*>> by_agent;
  int cut = 0, checked = 0;
  for (const auto& seg : sink.segs) {
    REQUIRE(!seg.steps.empty());
    REQUIRE(static_cast<int>(seg.steps.size()) <= c.t_train);
    if (!seg.terminal) {
      REQUIRE(static_cast<int>(seg.steps.size()) == c.t_train);
      ++cut;
    }
    by_agent[{seg.env, seg.agent}].push_back(&seg);
  }
  CHECK(cut > 0);
  for (const auto& [key, list] : by_agent) {
    for (std::size_t k = 0; k + 1 < list.size(); ++k) {
      const rl::Segment& a = *list[k];
      if (a.terminal) continue;  // the next segment belongs to a new episode
      const rl::Transition& last = a.steps.back();
      const rl::Transition& next = list[k + 1]->steps.front();
      // last.adv = r + gamma V(s') - V(s), where V(s') is the value stored with the next observation: the very
      // number (s' is evaluated once, at the cut, and the next step reuses it), so the equality is exact.
      const double delta = static_cast<double>(last.reward) + 0.99 * static_cast<double>(next.value) -
                           static_cast<double>(last.value);
      CHECK(last.adv == static_cast<float>(delta));
      ++checked;
    }
  }
  CHECK(checked > 0);
}

TEST_CASE("the s' of a segment cut is observed and evaluated once, and the data are those of observing it again", "[rl][rollout]") {
  Nets nets;
  const rl::RolloutConfig c = cfg(4, 2.5);
  // `once` keeps one policy version, so each cut's s' (observed and valued for the bootstrap) is what the next step
  // acts on; `again` changes the version every step, which forbids that and observes and values s' a second time.
  rl::RolloutCore once(c, *nets.actor, *nets.critic), again(c, *nets.actor, *nets.critic);
  Capture so, sa;
  for (int s = 0; s < 60; ++s) {
    once.step(so, 0.2, 0);
    again.step(sa, 0.2, s);
  }
  CHECK(once.reused_inputs() > 10);
  CHECK(again.reused_inputs() == 0);
  REQUIRE(so.segs.size() == sa.segs.size());
  for (std::size_t i = 0; i < so.segs.size(); ++i) {
    const auto& x = so.segs[i];
    const auto& y = sa.segs[i];
    REQUIRE(x.steps.size() == y.steps.size());
    for (std::size_t k = 0; k < x.steps.size(); ++k) {
      INFO("segment " << i << " step " << k);
      CHECK(x.steps[k].host == y.steps[k].host);
      CHECK(x.steps[k].other == y.steps[k].other);
      CHECK(x.steps[k].action == y.steps[k].action);
      CHECK(x.steps[k].logp == y.steps[k].logp);
      // Eigen's products round a sample's column differently with the batch's size (in a scratch run of the cpu
      // critic, 250 of 400 samples changed their last bits alone, 138 in pairs), so a value evaluated in another
      // batch can differ in its last bits.
      CHECK(x.steps[k].value == Approx(y.steps[k].value).epsilon(1e-6).margin(1e-7));
      CHECK(x.steps[k].adv == Approx(y.steps[k].adv).epsilon(1e-5).margin(1e-6));
    }
  }
}

TEST_CASE("episode ends, timeouts included, bootstrap from zero", "[rl][rollout]") {
  Nets nets;
  // A tight time budget makes timeouts common.
  rl::RolloutConfig c = cfg(50, 0.6);
  rl::RolloutCore core(c, *nets.actor, *nets.critic);
  Capture sink;
  for (int s = 0; s < 80; ++s) core.step(sink, 0.2, 0);
  const rl::EpisodeStats st = core.take_stats();
  CHECK(st.timeouts > 0);
  int terminal = 0;
  for (const auto& seg : sink.segs) {
    if (!seg.terminal) continue;
    const rl::Transition& last = seg.steps.back();
    CHECK(last.adv == Approx(last.reward - last.value).margin(1e-6));
    ++terminal;
  }
  CHECK(terminal == st.agent_episodes);
}

TEST_CASE("rollouts are reproducible and their state round-trips exactly", "[rl][rollout]") {
  Nets nets;
  const rl::RolloutConfig c = cfg(5, 2.5);
  rl::RolloutCore a(c, *nets.actor, *nets.critic);
  rl::RolloutCore b(c, *nets.actor, *nets.critic);
  Capture sa, sb;
  for (int s = 0; s < 17; ++s) {
    a.step(sa, 0.2, 0);
    b.step(sb, 0.2, 0);
  }
  const std::string state = a.save_state();
  rl::RolloutCore c2(c, *nets.actor, *nets.critic);
  c2.load_state(state);
  Capture s1, s2;
  for (int s = 0; s < 30; ++s) {
    a.step(s1, 0.2, 1);
    c2.step(s2, 0.2, 1);
  }
  REQUIRE(sa.segs.size() == sb.segs.size());
  REQUIRE(s1.segs.size() == s2.segs.size());
  REQUIRE(!s1.segs.empty());
  for (std::size_t i = 0; i < s1.segs.size(); ++i) {
    REQUIRE(s1.segs[i].steps.size() == s2.segs[i].steps.size());
    for (std::size_t k = 0; k < s1.segs[i].steps.size(); ++k) {
      CHECK(s1.segs[i].steps[k].action == s2.segs[i].steps[k].action);
      CHECK(s1.segs[i].steps[k].reward == s2.segs[i].steps[k].reward);
      CHECK(s1.segs[i].steps[k].host == s2.segs[i].steps[k].host);
    }
  }
  CHECK_THROWS(c2.load_state(state.substr(0, state.size() / 2)));
}

TEST_CASE("transitions record the policy version they were generated with", "[rl][rollout]") {
  Nets nets;
  rl::RolloutCore core(cfg(3, 2.5), *nets.actor, *nets.critic);
  Capture sink;
  for (int s = 0; s < 6; ++s) core.step(sink, 0.2, 7);
  REQUIRE(!sink.segs.empty());
  for (const auto& seg : sink.segs) {
    for (const auto& t : seg.steps) CHECK(t.policy_version == 7);
  }
}

TEST_CASE("greedy agents act with the shared policy's arg-max and are never trained on", "[rl][rollout]") {
  Nets nets;
  rl::RolloutConfig c = cfg(8, 2.5);
  c.scenario.min_agents = 3;
  c.scenario.mix = casrl::sim::PolicyMix{0.0, 0.5, 0.0, 0.5};
  rl::RolloutCore core(c, *nets.actor, *nets.critic);
  // Every segment is checked while its episode is still the environment's current one.
  struct RoleCheck final : rl::ExperienceSink {
    const rl::RolloutCore* core = nullptr;
    int learning = 0, other = 0;
    void push(rl::Segment&& s) override {
      (core->roles(s.env).at(s.agent) == casrl::sim::AgentRole::kLearning ? learning : other) += 1;
    }
  } sink;
  sink.core = &core;
  // Before each step, the arg-max of the actor on each greedy agent's own observation (a batch of one); after it,
  // the action that agent executed.
  int greedy_seen = 0, greedy_argmax = 0;
  snn::Batch<float> batch;
  std::vector<float> logits;
  casrl::sim::RawObservation raw;
  casrl::sim::NetInput in;
  for (int step = 0; step < 120; ++step) {
    std::vector<std::vector<int>> expect(3);
    for (std::size_t e = 0; e < 3; ++e) {
      const auto& w = core.world(e);
      expect[e].assign(static_cast<std::size_t>(w.num_agents()), -1);
      for (int i = 0; i < w.num_agents(); ++i) {
        if (core.roles(e)[static_cast<std::size_t>(i)] != casrl::sim::AgentRole::kGreedy || w.agent(i).done) continue;
        casrl::sim::observe(w, i, c.max_others, raw);
        casrl::sim::normalize(raw, casrl::sim::NormPrecision::kTrain, in);
        batch.clear();
        batch.add(in.host, in.n, in.others.data());
        nets.actor->act_logits(batch, logits);
        expect[e][static_cast<std::size_t>(i)] = snn::argmax(logits.data(), nets.actor->n_actions());
      }
    }
    core.step(sink, 0.1, 0);
    for (std::size_t e = 0; e < 3; ++e) {
      if (core.world(e).steps() == 0) continue;  // a new episode began
      for (std::size_t i = 0; i < expect[e].size(); ++i) {
        if (expect[e][i] < 0) continue;
        ++greedy_seen;
        const auto& a = core.world(e).agent(static_cast<int>(i));
        const auto want = casrl::sim::action_from_id(expect[e][i], a.pref_speed_mps);
        greedy_argmax += std::abs(a.last_action.speed_mps - want.speed_mps) < 1e-6 &&
                                 std::abs(a.last_action.dheading_rad - want.dheading_rad) < 1e-6
                             ? 1
                             : 0;
      }
    }
  }
  CHECK(sink.learning > 0);
  CHECK(sink.other == 0);
  CHECK(greedy_seen > 50);
  CHECK(greedy_argmax == greedy_seen);
}

TEST_CASE("greedy-learning episodes record the arg-max and its log-probability, the others keep sampling",
          "[rl][rollout]") {
  Nets nets;
  const rl::RolloutConfig c = greedy_learning_cfg(8);
  rl::RolloutCore core(c, *nets.actor, *nets.critic);
  // Each segment is checked while its episode is still the environment's current one: its recorded action against
  // the actor's arg-max on the recorded input (a batch of one).
  struct ArgmaxCheck final : rl::ExperienceSink {
    const rl::RolloutCore* core = nullptr;
    snn::ActorNet<float>* actor = nullptr;
    int greedy_steps = 0, greedy_argmax = 0, greedy_logp = 0, sampled_steps = 0, sampled_not_argmax = 0;
    void push(rl::Segment&& s) override {
      const bool greedy = core->greedy_learning(s.env);
      const int k = actor->n_actions();
      for (const rl::Transition& t : s.steps) {
        snn::Batch<float> batch;
        batch.add(t.host.data(), t.n, t.other.data());
        std::vector<float> logits;
        actor->act_logits(batch, logits);
        const int best = snn::argmax(logits.data(), k);
        if (greedy) {
          ++greedy_steps;
          greedy_argmax += t.action == best ? 1 : 0;
          const auto logp = snn::log_softmax(logits, k);
          greedy_logp += std::abs(logp[static_cast<std::size_t>(t.action)] - t.logp) < 1e-4f ? 1 : 0;
        } else {
          ++sampled_steps;
          sampled_not_argmax += t.action != best ? 1 : 0;
        }
      }
    }
  } sink;
  sink.core = &core;
  sink.actor = nets.actor.get();
  for (int step = 0; step < 200; ++step) core.step(sink, 0.1, 0);
  CHECK(sink.greedy_steps > 50);
  CHECK(sink.greedy_argmax == sink.greedy_steps);
  CHECK(sink.greedy_logp == sink.greedy_steps);
  CHECK(sink.sampled_steps > 50);
  CHECK(sink.sampled_not_argmax > sink.sampled_steps / 4);  // the untrained policy is close to uniform
}

TEST_CASE("a rollout state round-trips its greedy-learning flags, and a state written without them still loads",
          "[rl][rollout]") {
  Nets nets;
  const rl::RolloutConfig c = greedy_learning_cfg(5);
  rl::RolloutCore a(c, *nets.actor, *nets.critic);
  Capture sink;
  int flagged = 0;
  for (int s = 0; s < 200 && flagged == 0; ++s) {
    a.step(sink, 0.2, 0);
    for (std::size_t e = 0; e < 3; ++e) flagged += a.greedy_learning(e) ? 1 : 0;
  }
  REQUIRE(flagged > 0);
  const std::string state = a.save_state();
  rl::RolloutCore b(c, *nets.actor, *nets.critic);
  b.load_state(state);
  for (std::size_t e = 0; e < 3; ++e) CHECK(b.greedy_learning(e) == a.greedy_learning(e));
  // The block older builds did not write: a 4-byte tag and one byte per environment.
  const std::size_t older = state.size() - 4 - static_cast<std::size_t>(c.num_envs);
  rl::RolloutCore old(c, *nets.actor, *nets.critic);
  old.load_state(state.substr(0, older));
  for (std::size_t e = 0; e < 3; ++e) CHECK_FALSE(old.greedy_learning(e));
  CHECK(old.save_state().substr(0, older) == state.substr(0, older));
  std::string bad = state;
  bad[older] ^= 0x5a;  // the tag
  CHECK_THROWS_WITH(b.load_state(bad), Catch::Contains("greedy-learning block"));
}
