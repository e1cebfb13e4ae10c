#include "casrl/policy.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "config/checkpoint.h"
#include "config/config.h"
#include "core/error.h"
#include "core/rng.h"
#include "policy_internal.h"
#include "rl/learner_core.h"
#include "sim/action.h"
#include "sim/observation.h"
#include "sim/world.h"
#include "snn/ppo.h"

namespace casrl::policy {

struct Policy::Impl {
  std::unique_ptr<snn::ActorNet<float>> actor;
  std::int64_t version = 0;
  int max_neighbours = 1;
  std::string encoder, model_id;
  // Scratch reused between calls (a Policy is used by one thread at a time).
  sim::World world;
  std::vector<sim::Agent> agents;
  sim::RawObservation raw;
  snn::Batch<float> batch;  // network input of each row, in the order of `rows`
  std::vector<float> logits, row;
  std::vector<int> rows;  // state index of each batch row
  std::vector<float> all_logits;  // [rows, K]
};

namespace {

// One batched forward over every row. FastActor's result for a row does not depend on what else is in the batch
// (its kernels sum in a fixed order, snn/spike_product.h), so every decision is bit-identical to a single call on
// the same state: the embedded library and the server answer exactly alike.
void forward(Policy::Impl& m) { m.actor->act_logits(m.batch, m.all_logits); }

}  // namespace

const char* status_name(Status s) {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kNeighboursTruncated: return "neighbours_truncated";
    case Status::kBadSize: return "bad_size";
    case Status::kNonFinite: return "non_finite";
    case Status::kOutOfRange: return "out_of_range";
    case Status::kUnknownModel: return "unknown_model";
    case Status::kNoPolicy: return "no_policy";
    case Status::kInternal: return "internal";
  }
  return "unknown";
}

Status check(const RobotState& s, int max_neighbours, std::string* message) {
  auto fail = [&](Status st, std::string m) {
    if (message != nullptr) *message = std::move(m);
    return st;
  };
  const double own[] = {s.x_m, s.y_m, s.heading_rad, s.vx_mps, s.vy_mps, s.goal_x_m, s.goal_y_m, s.pref_speed_mps,
                        s.radius_m};
  static const char* const kOwnNames[] = {"x_m", "y_m", "heading_rad", "vx_mps", "vy_mps", "goal_x_m", "goal_y_m",
                                          "pref_speed_mps", "radius_m"};
  for (std::size_t i = 0; i < std::size(own); ++i) {
    if (!std::isfinite(own[i])) return fail(Status::kNonFinite, fmt::format("{} is {}", kOwnNames[i], own[i]));
  }
  if (s.neighbours.size() > static_cast<std::size_t>(kMaxNeighboursAccepted)) {
    return fail(Status::kBadSize, fmt::format("{} neighbours (at most {} accepted)", s.neighbours.size(),
                                              kMaxNeighboursAccepted));
  }
  for (std::size_t j = 0; j < s.neighbours.size(); ++j) {
    const Neighbour& n = s.neighbours[j];
    const double v[] = {n.x_m, n.y_m, n.vx_mps, n.vy_mps, n.radius_m};
    for (double x : v) {
      if (!std::isfinite(x)) return fail(Status::kNonFinite, fmt::format("neighbour {} has a non-finite value {}", j, x));
    }
    if (n.radius_m < 0) return fail(Status::kOutOfRange, fmt::format("neighbour {} radius_m {} < 0", j, n.radius_m));
  }
  if (s.radius_m <= 0) return fail(Status::kOutOfRange, fmt::format("radius_m {} must be > 0", s.radius_m));
  if (s.pref_speed_mps <= 0) {
    return fail(Status::kOutOfRange, fmt::format("pref_speed_mps {} must be > 0", s.pref_speed_mps));
  }
  if (static_cast<int>(s.neighbours.size()) > max_neighbours) {
    return fail(Status::kNeighboursTruncated,
                fmt::format("{} neighbours, the model observes {}: kept the nearest {}", s.neighbours.size(),
                            max_neighbours, max_neighbours));
  }
  if (message != nullptr) message->clear();
  return Status::kOk;
}

int trained_max_neighbours(const config::TrainConfig& cfg) {
  int n = 2;
  for (const auto& st : cfg.curriculum()) n = std::max(n, st.max_agents());
  return n - 1;
}

Policy make_policy(std::unique_ptr<snn::ActorNet<float>> actor, const config::TrainConfig& cfg, std::int64_t version,
                   const Options& opt) {
  auto impl = std::make_unique<Policy::Impl>();
  impl->encoder = cfg.actor().encoder();
  impl->actor = std::move(actor);
  impl->version = version;
  impl->max_neighbours = opt.max_neighbours > 0 ? opt.max_neighbours : trained_max_neighbours(cfg);
  impl->model_id = fmt::format("{}-{:016x}", impl->encoder, rl::net_hash(cfg));
  return Policy(std::move(impl));
}

RobotState state_of(const sim::World& world, int i) {
  const sim::Agent& a = world.agent(i);
  RobotState s;
  s.x_m = a.px;
  s.y_m = a.py;
  s.heading_rad = a.heading_rad;
  s.vx_mps = a.vx;
  s.vy_mps = a.vy;
  s.goal_x_m = a.gx;
  s.goal_y_m = a.gy;
  s.pref_speed_mps = a.pref_speed_mps;
  s.radius_m = a.radius_m;
  for (int j = 0; j < world.num_agents(); ++j) {
    if (j == i) continue;
    const sim::Agent& o = world.agent(j);
    s.neighbours.push_back({o.px, o.py, o.vx, o.vy, o.radius_m});
  }
  return s;
}

namespace {

Policy from_checkpoint_message(const config::Checkpoint& ck, const std::string& what, const Options& opt) {
  auto actor = snn::make_actor<float>(ck.config().actor().encoder(), config::actor_config(ck.config()));
  config::unpack_params(ck.actor(), actor->params(), what + " actor");
  actor->params_changed();
  return make_policy(std::move(actor), ck.config(), ck.update(), opt);
}

}  // namespace

Policy Policy::from_checkpoint(const std::string& path, const Options& opt) {
  return from_checkpoint_message(config::read_checkpoint(path), path, opt);
}

Policy Policy::from_checkpoint_bytes(const std::string& bytes, const std::string& what, const Options& opt) {
  return from_checkpoint_message(config::decode_checkpoint(bytes, what), what, opt);
}

Policy::Policy(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Policy::Policy(Policy&&) noexcept = default;
Policy& Policy::operator=(Policy&&) noexcept = default;
Policy::~Policy() = default;

std::int64_t Policy::version() const { return impl_->version; }
int Policy::max_neighbours() const { return impl_->max_neighbours; }
std::string Policy::encoder() const { return impl_->encoder; }
std::string Policy::model_id() const { return impl_->model_id; }

Decision Policy::act(const RobotState& state) {
  Decision d;
  act(std::span<const RobotState>(&state, 1), std::span<Decision>(&d, 1));
  return d;
}

void Policy::act(std::span<const RobotState> states, std::span<Decision> out) {
  if (out.size() != states.size()) throw Error("Policy::act: states and decisions differ in size");
  Impl& m = *impl_;
  m.rows.clear();
  m.batch.clear();
  for (std::size_t i = 0; i < states.size(); ++i) {
    const RobotState& s = states[i];
    Decision& d = out[i];
    d = Decision{};
    d.status = check(s, m.max_neighbours, &d.message);
    if (refused(d.status)) continue;
    // The simulator's own observation: a world of the robot (agent 0, ego frame from its pose and goal) and its
    // neighbours, observed as common/sim observes an agent (nearest first, at most max_neighbours).
    m.agents.assign(1 + s.neighbours.size(), sim::Agent{});
    sim::Agent& h = m.agents[0];
    h.px = s.x_m;
    h.py = s.y_m;
    h.gx = s.goal_x_m;
    h.gy = s.goal_y_m;
    h.heading_rad = s.heading_rad;
    h.vx = s.vx_mps;
    h.vy = s.vy_mps;
    h.radius_m = s.radius_m;
    h.pref_speed_mps = s.pref_speed_mps;
    sim::update_ego_frame(h);
    for (std::size_t j = 0; j < s.neighbours.size(); ++j) {
      sim::Agent& o = m.agents[j + 1];
      o.id = static_cast<int>(j + 1);
      o.px = s.neighbours[j].x_m;
      o.py = s.neighbours[j].y_m;
      o.vx = s.neighbours[j].vx_mps;
      o.vy = s.neighbours[j].vy_mps;
      o.radius_m = s.neighbours[j].radius_m;
    }
    m.world.restore(m.agents, 0, false);
    sim::observe(m.world, 0, m.max_neighbours, m.raw);
    const auto slot = m.batch.add(m.raw.num_others);
    sim::normalize(m.raw, sim::NormPrecision::kEval, slot.host, slot.other);
    m.rows.push_back(static_cast<int>(i));
    d.neighbours_used = m.raw.num_others;
  }
  if (m.rows.empty()) return;
  forward(m);
  const int k = m.actor->n_actions();
  for (std::size_t r = 0; r < m.rows.size(); ++r) {
    const RobotState& s = states[static_cast<std::size_t>(m.rows[r])];
    Decision& d = out[static_cast<std::size_t>(m.rows[r])];
    const float* lg = &m.all_logits[r * static_cast<std::size_t>(k)];
    int a = 0;
    if (s.sample) {
      m.row.assign(lg, lg + k);
      const std::vector<float> p = snn::softmax(m.row, k);
      SplitMix64 rng(s.seed);
      a = snn::sample_categorical(p.data(), k, rng);
    } else {
      a = snn::argmax(lg, k);
    }
    const sim::Action act = sim::action_from_id(a, s.pref_speed_mps);
    d.action = a;
    d.speed_mps = act.speed_mps;
    d.dheading_rad = act.dheading_rad;
    d.policy_version = m.version;
  }
}

}  // namespace casrl::policy
