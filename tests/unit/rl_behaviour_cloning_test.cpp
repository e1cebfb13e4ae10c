// Behaviour cloning from ORCA (rl/behaviour_cloning.h): labels are the nearest discrete action, demonstrations are
// reproducible with complete returns, and fitting raises the actor's agreement with ORCA on held-out decisions and
// lowers the critic's error.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "config/config.h"
#include "core/error.h"
#include "rl/behaviour_cloning.h"
#include "rl/session.h"
#include "sim/action.h"

namespace rl = casrl::rl;
namespace sim = casrl::sim;

TEST_CASE("nearest_action maps each table action to itself and clips what the table cannot do", "[rl][bc]") {
  const double v_pref = 1.3;
  for (int id = 0; id < sim::kNumActions; ++id) CHECK(rl::nearest_action(sim::action_from_id(id, v_pref), v_pref) == id);
  // ORCA's stop-and-turn beyond the table's pi/6 is the zero-speed turn; a slightly slow straight move is full speed
  // straight on, a third of v_pref is the half-speed move.
  CHECK(rl::nearest_action({0.0, 1.2, false}, v_pref) == 10);
  CHECK(rl::nearest_action({0.0, -0.9, false}, v_pref) == 8);
  CHECK(rl::nearest_action({0.0, 0.01, false}, v_pref) == 9);
  CHECK(rl::nearest_action({0.95 * v_pref, 0.0, false}, v_pref) == 2);
  CHECK(rl::nearest_action({0.4 * v_pref, 0.0, false}, v_pref) == 6);
  CHECK(rl::nearest_action({2.0 * v_pref, std::numbers::pi / 6, false}, v_pref) == 4);
}

TEST_CASE("ORCA demonstrations are reproducible, labelled in range, with complete returns", "[rl][bc]") {
  const auto cfg = casrl::config::preset("cpu");
  const rl::Demonstrations a = rl::collect_orca_demonstrations(cfg, 4, 3000, 7, rl::DemoSplit::kTrain);
  const rl::Demonstrations b = rl::collect_orca_demonstrations(cfg, 4, 3000, 7, rl::DemoSplit::kTrain);
  const rl::Demonstrations c = rl::collect_orca_demonstrations(cfg, 4, 3000, 8, rl::DemoSplit::kTrain);
  // The held-out split of the same seed: other episodes.
  const rl::Demonstrations h = rl::collect_orca_demonstrations(cfg, 4, 3000, 7, rl::DemoSplit::kHeldOut);
  REQUIRE(a.labels.size() >= 3000);
  REQUIRE(a.inputs.B == static_cast<int>(a.labels.size()));
  REQUIRE(a.returns.size() == a.labels.size());
  a.inputs.check("demonstrations");
  CHECK(a.inputs.max_length() <= 3);
  CHECK(a.episodes > 10);
  CHECK(a.labels == b.labels);
  CHECK(a.inputs.other == b.inputs.other);
  CHECK(a.returns == b.returns);
  CHECK(a.inputs.host != c.inputs.host);
  CHECK(a.inputs.host != h.inputs.host);
  std::vector<int> seen(sim::kNumActions, 0);
  for (std::size_t i = 0; i < a.labels.size(); ++i) {
    REQUIRE(a.labels[i] >= 0);
    REQUIRE(a.labels[i] < sim::kNumActions);
    ++seen[static_cast<std::size_t>(a.labels[i])];
    REQUIRE(std::isfinite(a.returns[i]));
  }
  CHECK(seen[2] > 0);  // ORCA mostly drives straight at full speed
  int kinds = 0;
  for (int s : seen) kinds += s > 0 ? 1 : 0;
  CHECK(kinds >= 4);
  CHECK_THROWS_AS(rl::collect_orca_demonstrations(cfg, 4, 0, 7, rl::DemoSplit::kTrain), casrl::UsageError);
  CHECK_THROWS_AS(rl::collect_orca_demonstrations(cfg, 1, 10, 7, rl::DemoSplit::kTrain), casrl::UsageError);
}

TEST_CASE("behaviour cloning raises held-out agreement with ORCA and lowers the critic's error", "[rl][bc]") {
  auto cfg = casrl::config::preset("cpu");
  cfg.set_seed(3);
  const rl::Demonstrations train = rl::collect_orca_demonstrations(cfg, 3, 12000, 11, rl::DemoSplit::kTrain);
  const rl::Demonstrations held = rl::collect_orca_demonstrations(cfg, 3, 1500, 11, rl::DemoSplit::kHeldOut);
  // The share of the most common label: what a policy that ignores its input can reach.
  std::vector<int> count(sim::kNumActions, 0);
  for (int l : held.labels) ++count[static_cast<std::size_t>(l)];
  const double majority = static_cast<double>(*std::max_element(count.begin(), count.end())) /
                          static_cast<double>(held.labels.size());
  rl::LearnerSession s = rl::LearnerSession::fresh(cfg);
  const auto [agree0, mse0] = rl::bc_scores(s.core->actor(), s.core->critic(), held);
  rl::BcOptions opt;
  opt.epochs = 8;
  opt.minibatch = 256;
  opt.lr = 1e-3;
  casrl::SplitMix64 rng = rl::bc_shuffle_stream(11);
  int reported = 0;
  const auto epochs = rl::behaviour_clone(s.core->actor(), s.core->critic(), train, held, opt, rng,
                                          [&](const rl::BcEpochStats&) { ++reported; });
  REQUIRE(epochs.size() == 8);
  CHECK(reported == 8);
  const auto [agree1, mse1] = rl::bc_scores(s.core->actor(), s.core->critic(), held);
  INFO("agreement " << agree0 << " -> " << agree1 << " (majority label " << majority << "), value MSE " << mse0
                     << " -> " << mse1);
  CHECK(agree1 == Approx(epochs.back().held_out_agreement));
  CHECK(agree1 > agree0 + 0.2);
  CHECK(agree1 > majority + 0.05);
  CHECK(mse1 < 0.8 * mse0);
  CHECK(epochs.back().train_loss < epochs.front().train_loss);

  // A stop request ends the fit after the current minibatch, before the epoch is reported.
  std::atomic<bool> stop{true};
  opt.stop = &stop;
  CHECK(rl::behaviour_clone(s.core->actor(), s.core->critic(), train, held, opt, rng).empty());
  opt.stop = nullptr;
  opt.epochs = 0;
  CHECK_THROWS_AS(rl::behaviour_clone(s.core->actor(), s.core->critic(), train, held, opt, rng), casrl::UsageError);
}
