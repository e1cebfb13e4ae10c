#include "sim/world.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "sim/geometry.h"

namespace casrl::sim {

World::World(WorldConfig cfg) : cfg_(cfg) {}

void update_ego_frame(Agent& a) {
  const double dx = a.gx - a.px;
  const double dy = a.gy - a.py;
  const double d = norm2d(dx, dy);
  if (d > 1e-8) {
    a.ref_prll_x = dx / d;
    a.ref_prll_y = dy / d;
  } else {
    a.ref_prll_x = dx;
    a.ref_prll_y = dy;
  }
  a.dist_to_goal_m = d;
  // phi is measured against the normalised vector (spec 1.11.2).
  a.heading_ego_rad = wrap_angle(a.heading_rad - std::atan2(a.ref_prll_y, a.ref_prll_x));
}

void World::reset(std::span<const AgentSpec> specs) {
  agents_.clear();
  agents_.reserve(specs.size());
  const double goal_sq = cfg_.goal_threshold_m * cfg_.goal_threshold_m;
  (void)goal_sq;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const AgentSpec& s = specs[i];
    Agent a;
    a.id = static_cast<int>(i);
    a.px = s.start_x;
    a.py = s.start_y;
    a.gx = s.goal_x;
    a.gy = s.goal_y;
    a.radius_m = s.radius_m;
    a.pref_speed_mps = s.pref_speed_mps;
    a.heading_rad = s.heading_rad;
    a.learning = s.learning;
    a.straight_line_time_s =
        (norm2d(s.goal_x - s.start_x, s.goal_y - s.start_y) - cfg_.goal_threshold_m) / s.pref_speed_mps;
    a.time_remaining_s = std::max(cfg_.max_time_ratio * a.straight_line_time_s, cfg_.dt_s);
    update_ego_frame(a);
    agents_.push_back(a);
  }
  rewards_.assign(specs.size(), 0.0);
  steps_ = 0;
  game_over_ = false;
}

void World::restore(std::vector<Agent> agents, std::int64_t steps, bool game_over) {
  agents_ = std::move(agents);
  rewards_.assign(agents_.size(), 0.0);
  steps_ = steps;
  game_over_ = game_over;
}

void World::move_agent(Agent& a, const Action& act) {
  // Every action is rounded to float32 before the move (spec 1.11.1).
  const double speed = to_f32(act.speed_mps);
  const double dtheta = to_f32(act.dheading_rad);
  if (act.goal_here) {
    a.gx = a.px;
    a.gy = a.py;
  }
  a.last_action = Action{speed, dtheta, act.goal_here};
  a.heading_rad = wrap_angle(dtheta + a.heading_rad);
  const double c = std::cos(a.heading_rad);
  const double s = std::sin(a.heading_rad);
  a.px += (speed * c) * cfg_.dt_s;
  a.py += (speed * s) * cfg_.dt_s;
  a.vx = speed * c;
  a.vy = speed * s;
  update_ego_frame(a);
  const double gdx = a.px - a.gx;
  const double gdy = a.py - a.gy;
  a.at_goal = gdx * gdx + gdy * gdy <= cfg_.goal_threshold_m * cfg_.goal_threshold_m;
  a.time_remaining_s -= cfg_.dt_s;
  a.t_s += cfg_.dt_s;
  a.timed_out = a.time_remaining_s <= 0.0;
}

bool World::step(std::span<const Action> actions, double omega_g) {
  // Commit every move; done agents freeze (v = 0) and stay as obstacles.
  for (std::size_t i = 0; i < agents_.size(); ++i) {
    Agent& a = agents_[i];
    if (a.done) {
      a.vx = 0.0;
      a.vy = 0.0;
      a.was_at_goal_already = a.at_goal;
      a.was_in_collision_already = a.in_collision;
      a.moved_last_step = false;
      continue;
    }
    move_agent(a, actions[i]);
    a.moved_last_step = true;
  }
  compute_rewards(omega_g);
  bool over = true;
  bool any_learning = false;
  for (Agent& a : agents_) {
    a.done = a.at_goal || a.timed_out || a.in_collision;
    if (cfg_.end_when_all_agents_done || a.learning) {
      any_learning = any_learning || a.learning;
      over = over && a.done;
    }
  }
  if (!cfg_.end_when_all_agents_done && !any_learning) {
    // No learning agent: fall back to "all agents done".
    over = std::all_of(agents_.begin(), agents_.end(), [](const Agent& a) { return a.done; });
  }
  ++steps_;
  game_over_ = over;
  return over;
}

void World::compute_rewards(double omega_g) {
  const std::size_t n = agents_.size();
  for (std::size_t i = 0; i < n; ++i) {
    Agent& a = agents_[i];
    double r = 0.0;
    // Progress; a stored distance of 0 means "none yet", so the first step gives 0 (spec §5.2).
    const double d_prev = a.prev_dist_m == 0.0 ? a.dist_to_goal_m : a.prev_dist_m;
    r += omega_g * (d_prev - a.dist_to_goal_m);
    a.prev_dist_m = a.dist_to_goal_m;
    if (a.at_goal) {
      r = a.was_at_goal_already ? 4.0 * r : cfg_.reward_at_goal;
    } else if (!a.was_in_collision_already) {
      double d_min = std::numeric_limits<double>::infinity();
      for (std::size_t j = 0; j < n; ++j) {
        if (j == i) continue;
        const Agent& b = agents_[j];
        const double d = norm2d(a.px - b.px, a.py - b.py) - (a.radius_m + b.radius_m);
        d_min = std::min(d_min, d);
      }
      if (d_min <= 0.0) {
        r += cfg_.reward_collision;
        a.in_collision = true;
      } else if (d_min <= cfg_.close_range_m) {
        r += cfg_.omega_c * (10.0 * d_min - 1.0);
      }
    }
    rewards_[i] = std::clamp(r, -1.0, 1.0);
  }
}

}  // namespace casrl::sim
