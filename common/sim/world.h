#pragma once
// The multi-agent world of spec §1: disc agents with unicycle dynamics, a two-phase step (every agent's
// action is decided from the same old state by the caller, then all moves commit here), the goal /
// collision / timeout rules and the reward of §5.
#include <cstdint>
#include <span>
#include <vector>

#include "sim/action.h"

namespace casrl::sim {

struct WorldConfig {
  double dt_s = 0.2;
  double goal_threshold_m = 0.2;
  double max_time_ratio = 2.5;  // time budget = max(ratio * straight-line time, dt): 2.5 training, 10 table1
  double omega_c = 0.5;         // close-range penalty weight (reward §5)
  double close_range_m = 0.1;
  double reward_at_goal = 1.0;
  double reward_collision = -1.0;
  // Game over when every learning agent is done (training) or when every agent is done (evaluation).
  bool end_when_all_agents_done = false;
};

// One agent of a scenario (a row of a test case plus what the scenario decides).
struct AgentSpec {
  double start_x = 0, start_y = 0;
  double goal_x = 0, goal_y = 0;
  double pref_speed_mps = 1.0;
  double radius_m = 0.5;
  double heading_rad = 0.0;  // initial heading; scenarios set atan2(goal - start) to face the goal
  bool learning = false;     // controlled by the learned policy; decides game over in training
};

struct Agent {
  int id = 0;
  double px = 0, py = 0;
  double gx = 0, gy = 0;
  double radius_m = 0.5;
  double pref_speed_mps = 1.0;
  double heading_rad = 0.0;
  double vx = 0, vy = 0;
  // Ego frame: goal-aligned (spec 1.2), recomputed only when the agent moves.
  double ref_prll_x = 1, ref_prll_y = 0;
  double dist_to_goal_m = 0;
  double heading_ego_rad = 0;  // phi = wrap(theta - bearing of the goal)
  double straight_line_time_s = 0;
  double time_remaining_s = 0;
  double t_s = 0;
  double prev_dist_m = 0;  // reward bookkeeping; 0 means "take the current distance"
  bool learning = false;
  bool at_goal = false;
  bool in_collision = false;
  bool timed_out = false;
  bool done = false;
  bool was_at_goal_already = false;
  bool was_in_collision_already = false;
  bool moved_last_step = false;  // executed a move in the last step (not frozen)
  Action last_action{};          // float32-rounded action executed in the last step

  double ref_orth_x() const { return -ref_prll_y; }
  double ref_orth_y() const { return ref_prll_x; }
};

class World {
 public:
  explicit World(WorldConfig cfg = {});

  // Starts an episode with fresh agents (ids are indices in `agents`).
  void reset(std::span<const AgentSpec> agents);

  // Phase two of a step: applies `actions` (one per agent; ignored for done agents), then rewards,
  // collisions and done flags. `omega_g` is the progress weight of this step. Returns game over.
  bool step(std::span<const Action> actions, double omega_g);

  const WorldConfig& config() const { return cfg_; }
  int num_agents() const { return static_cast<int>(agents_.size()); }
  const std::vector<Agent>& agents() const { return agents_; }
  const Agent& agent(int i) const { return agents_[static_cast<std::size_t>(i)]; }
  // Reward of each agent in the last step (clipped).
  const std::vector<double>& rewards() const { return rewards_; }
  bool game_over() const { return game_over_; }
  std::int64_t steps() const { return steps_; }

  // Restores a state saved from agents()/steps()/game_over() (checkpoints of in-progress episodes).
  void restore(std::vector<Agent> agents, std::int64_t steps, bool game_over);

 private:
  void move_agent(Agent& a, const Action& act);
  void compute_rewards(double omega_g);

  WorldConfig cfg_;
  std::vector<Agent> agents_;
  std::vector<double> rewards_;
  std::int64_t steps_ = 0;
  bool game_over_ = false;
};

// Goal-aligned ego frame, distance to goal and phi of `a` from its position, goal and heading.
void update_ego_frame(Agent& a);

}  // namespace casrl::sim
