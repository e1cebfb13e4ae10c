#include "rl/log_columns.h"

#include <fmt/format.h>

#include <cmath>

namespace casrl::rl {

namespace {

std::string or_empty(bool have, double v, const char* f) {
  return have && !std::isnan(v) ? fmt::format(fmt::runtime(f), v) : std::string();
}

}  // namespace

void set_loss_columns(config::CsvRow& row, const UpdateStats& us) {
  row.set("policy_loss", fmt::format("{:.6g}", us.policy_loss))
      .set("value_loss", fmt::format("{:.6g}", us.value_loss))
      .set("entropy", fmt::format("{:.6g}", us.entropy))
      .set("approx_kl", fmt::format("{:.6g}", us.approx_kl));
}

void set_episode_columns(config::CsvRow& row, const EpisodeStats& es) {
  const bool have = es.agent_episodes > 0;  // rates of an update without finished episodes are missing, not 0
  row.set("episodes", fmt::format("{}", es.agent_episodes))
      .set("goal_rate", or_empty(have, es.goal_rate(), "{:.4f}"))
      .set("collision_rate", or_empty(have, es.collision_rate(), "{:.4f}"))
      .set("timeout_rate", or_empty(have, es.timeout_rate(), "{:.4f}"))
      .set("mean_reward", or_empty(have, es.mean_reward(), "{:.5f}"));
}

void set_eval_columns(config::CsvRow& row, double eval_goal_rate, double eval_reward) {
  row.set("eval_goal_rate", or_empty(true, eval_goal_rate, "{:.4f}"))
      .set("eval_reward", or_empty(true, eval_reward, "{:.5f}"));
}

}  // namespace casrl::rl
