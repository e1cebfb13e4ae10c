// Learner: a failure inside a minibatch part (here an out-of-range action) reaches the caller as an exception with
// one or two threads (it used to destroy a joinable std::thread: std::terminate); updates are deterministic for a
// given thread count.
#include <catch2/catch.hpp>

#include "core/error.h"
#include "core/rng.h"
#include "rl/learner.h"
#include "snn/net.h"
#include "../support/tiny_nets.h"

namespace rl = casrl::rl;
namespace snn = casrl::snn;
using casrl::testing::tiny_actor;
using casrl::testing::tiny_critic;

namespace {

rl::ReplayMemory memory(int n, casrl::SplitMix64& rng) {
  rl::ReplayMemory m(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    rl::Transition t;
    for (float& h : t.host) h = static_cast<float>(rng.uniform(-1, 1));
    t.n = static_cast<int>(rng.uniform_int(0, 5));
    for (int k = 0; k < 7 * t.n; ++k) t.other.push_back(static_cast<float>(rng.uniform(-1.5, 1.5)));
    t.action = static_cast<int>(rng.uniform_int(0, 10));
    t.logp = -2.4F;
    t.adv = static_cast<float>(rng.uniform(-1, 1));
    t.ret = static_cast<float>(rng.uniform(-1, 1));
    m.push(std::move(t));
  }
  return m;
}

struct Setup {
  std::unique_ptr<snn::ActorNet<float>> actor = snn::make_actor<float>("spikegtr_atf", tiny_actor());
  std::unique_ptr<snn::ValueNet<float>> critic = snn::make_critic<float>("gtr_mean", tiny_critic());
  rl::PpoParams p;
  std::unique_ptr<rl::Learner> learner;
  explicit Setup(int threads) {
    auto rng = casrl::make_stream(3, {});
    actor->init(rng);
    critic->init(rng);
    p.epochs = 2;
    p.minibatch_size = 16;
    learner = std::make_unique<rl::Learner>(*actor, *critic, p, threads, "spikegtr_atf", tiny_actor(), "gtr_mean",
                                            tiny_critic());
  }
};

}  // namespace

TEST_CASE("a failing minibatch part throws to the caller with 1 and 2 threads", "[rl][learner]") {
  for (int threads : {1, 2}) {
    for (int bad : {0, 5, 10, 15}) {  // shuffled into the caller's or the worker's part
      INFO("threads " << threads << ", bad row " << bad);
      Setup s(threads);
      casrl::SplitMix64 rng(7);
      rl::ReplayMemory m = memory(16, rng);
      const_cast<rl::Transition&>(m.data()[static_cast<std::size_t>(bad)]).action = 99;
      casrl::SplitMix64 shuffle(1);
      // Whichever thread's part holds the row, update throws.
      CHECK_THROWS_WITH(s.learner->update(m, rl::UpdateRates{1e-3, 0.02}, shuffle), Catch::Contains("action 99 out of range"));
      // The learner stays usable.
      const_cast<rl::Transition&>(m.data()[static_cast<std::size_t>(bad)]).action = 1;
      CHECK_NOTHROW(s.learner->update(m, rl::UpdateRates{1e-3, 0.02}, shuffle));
    }
  }
}

TEST_CASE("learner updates are deterministic for a given thread count", "[rl][learner]") {
  for (int threads : {1, 2}) {
    std::vector<std::vector<float>> first;
    for (int run = 0; run < 2; ++run) {
      Setup s(threads);
      casrl::SplitMix64 rng(9);
      const rl::ReplayMemory m = memory(40, rng);
      casrl::SplitMix64 shuffle(4);
      const rl::UpdateStats st = s.learner->update(m, rl::UpdateRates{1e-3, 0.02}, shuffle);
      CHECK(st.samples == 40);
      std::vector<std::vector<float>> vals;
      for (const auto& p : s.actor->params().all()) vals.push_back(p.value);
      for (const auto& p : s.critic->params().all()) vals.push_back(p.value);
      if (run == 0) {
        first = vals;
      } else {
        CHECK(vals == first);
      }
    }
  }
}
