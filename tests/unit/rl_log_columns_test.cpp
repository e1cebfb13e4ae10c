// The columns train_log.csv and learner_log.csv share: the same text in both logs, and empty (not 0) where an
// update has no finished episode or no fixed evaluation.
#include <catch2/catch.hpp>

#include <cmath>

#include "config/train_log.h"
#include "rl/log_columns.h"

namespace rl = casrl::rl;

namespace {

const std::vector<std::string> kColumns = {"episodes",    "goal_rate", "collision_rate", "timeout_rate",
                                           "mean_reward", "policy_loss", "value_loss",   "entropy",
                                           "approx_kl",   "eval_goal_rate", "eval_reward"};

std::vector<std::string> cells(const rl::EpisodeStats& es, double eval_goal, double eval_reward) {
  casrl::config::CsvRow row(kColumns);
  rl::UpdateStats us;
  us.policy_loss = 0.125;
  us.value_loss = 2.5e-7;
  us.entropy = 1.5;
  us.approx_kl = -0.001;
  rl::set_loss_columns(row, us);
  rl::set_episode_columns(row, es);
  rl::set_eval_columns(row, eval_goal, eval_reward);
  return row.cells();
}

}  // namespace

TEST_CASE("an update with finished episodes and an evaluation fills every shared column", "[log]") {
  rl::EpisodeStats es;
  es.agent_episodes = 8;
  es.goals = 6;
  es.collisions = 1;
  es.timeouts = 1;
  es.reward_sum = 10.0;
  const auto c = cells(es, 0.95, 1.6);
  CHECK(c == std::vector<std::string>{"8", "0.7500", "0.1250", "0.1250", "1.25000", "0.125", "2.5e-07", "1.5",
                                      "-0.001", "0.9500", "1.60000"});
}

TEST_CASE("an update without finished episodes or evaluation leaves those cells empty, not 0", "[log]") {
  const auto c = cells(rl::EpisodeStats{}, NAN, NAN);
  CHECK(c == std::vector<std::string>{"0", "", "", "", "", "0.125", "2.5e-07", "1.5", "-0.001", "", ""});
}
