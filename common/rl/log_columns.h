#pragma once
// The columns that `casrl train`'s train_log.csv and the fleet learner's learner_log.csv share, formatted in one
// place. A value that does not exist for an update (no episode finished, no fixed evaluation due) is an empty cell,
// which the log reader reads as NaN and `casrl plot` leaves out.
#include "config/train_log.h"
#include "rl/learner.h"
#include "rl/rollout.h"

namespace casrl::rl {

// policy_loss, value_loss, entropy, approx_kl.
void set_loss_columns(config::CsvRow& row, const UpdateStats& us);
// episodes, goal_rate, collision_rate, timeout_rate, mean_reward.
void set_episode_columns(config::CsvRow& row, const EpisodeStats& es);
// eval_goal_rate, eval_reward (NaN: not evaluated at this update).
void set_eval_columns(config::CsvRow& row, double eval_goal_rate, double eval_reward);

}  // namespace casrl::rl
