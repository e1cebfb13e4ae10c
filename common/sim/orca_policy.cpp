// The gym's RVO policy protocol (spec 1.10) around casrl's own ORCA solver.
#include <cmath>
#include <numbers>

#include "orca/orca.h"
#include "sim/baseline_policies.h"
#include "sim/geometry.h"

namespace casrl::sim {

namespace {

// Python's float a % b (result has the sign of b), which the gym applies to atan2.
double python_mod(double a, double b) {
  double m = std::fmod(a, b);
  if (m != 0.0 && ((b < 0) != (m < 0))) m += b;
  return m;
}

class OrcaPolicy final : public Policy {
 public:
  explicit OrcaPolicy(const OrcaPolicyConfig& cfg) : cfg_(cfg) {}
  std::string name() const override { return "orca"; }

  void decide(const World& world, std::span<const int> ids, std::span<Action> actions) override {
    const int n = world.num_agents();
    const auto nz = static_cast<std::size_t>(n);
    agents_.resize(nz);
    new_v_.resize(nz);
    // RVO2 holds float32 values; copy every agent, done ones included (they stay obstacles).
    for (int i = 0; i < n; ++i) {
      const Agent& a = world.agent(i);
      orca::AgentState& s = agents_[static_cast<std::size_t>(i)];
      s.position = {to_f32(a.px), to_f32(a.py)};
      s.velocity = {to_f32(a.vx), to_f32(a.vy)};
      const double gdx = a.gx - a.px;
      const double gdy = a.gy - a.py;
      const double gd = norm2d(gdx, gdy);
      // The gym computes (v_pref / |g - p|) * (g - p).
      const double k = gd > 0 ? a.pref_speed_mps / gd : 0.0;
      s.pref_velocity = {to_f32(k * gdx), to_f32(k * gdy)};
      s.radius = to_f32(cfg_.radius_inflation * a.radius_m);
      s.max_speed = to_f32(a.pref_speed_mps);
    }
    const float dt_f = static_cast<float>(world.config().dt_s);
    orca::Params p;
    p.time_horizon_s = cfg_.time_horizon_s;
    p.time_step_s = static_cast<double>(dt_f);
    p.precision = cfg_.precision;
    orca::compute_velocities(agents_, p, new_v_, ws_);
    const double inv_dt = 1.0 / world.config().dt_s;
    for (std::size_t k = 0; k < ids.size(); ++k) {
      const auto i = static_cast<std::size_t>(ids[k]);
      const Agent& a = world.agent(ids[k]);
      // RVO2 moves in float32: position += velocity * timeStep.
      const float vx = static_cast<float>(new_v_[i].x);
      const float vy = static_cast<float>(new_v_[i].y);
      const float nx = static_cast<float>(agents_[i].position.x) + vx * dt_f;
      const float ny = static_cast<float>(agents_[i].position.y) + vy * dt_f;
      const double dpx = static_cast<double>(nx) - a.px;
      const double dpy = static_cast<double>(ny) - a.py;
      double dtheta = wrap_angle(python_mod(std::atan2(dpy, dpx), 2.0 * std::numbers::pi) - a.heading_rad);
      double speed = inv_dt * norm2d(dpx, dpy);
      if (std::abs(dtheta) > cfg_.max_turn_rad) {
        dtheta = std::copysign(cfg_.max_turn_rad, dtheta);
        speed = 0.0;  // stop and turn
      }
      actions[k] = Action{speed, dtheta, false};
    }
  }

 private:
  OrcaPolicyConfig cfg_;
  std::vector<orca::AgentState> agents_;
  std::vector<orca::Vec2> new_v_;
  orca::Workspace ws_;
};

}  // namespace

std::unique_ptr<Policy> make_orca_policy(const OrcaPolicyConfig& cfg) { return std::make_unique<OrcaPolicy>(cfg); }

}  // namespace casrl::sim
