// casrl::policy (the embeddable policy the server also uses): checks name each bad field, a batch decides like
// single calls, too many neighbours keep the nearest exactly as the simulator observes, and decisions equal the
// demo's SnnPolicy on the same world.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "casrl/policy.h"
#include "policy/policy_internal.h"
#include "rl/snn_policy.h"
#include "sim/geometry.h"
#include "rl/trainer.h"
#include "sim/scenario.h"

namespace policy = casrl::policy;
namespace fs = std::filesystem;

namespace {
const fs::path kModel = fs::path(CASRL_SOURCE_DIR) / "models" / "casrl-cpu.ckpt";

casrl::sim::World circle_world(int n, int steps) {
  casrl::sim::World w;
  w.reset(casrl::sim::demo_circle(n, 4.0));
  for (int s = 0; s < steps; ++s) {
    std::vector<casrl::sim::Action> a(static_cast<std::size_t>(n), casrl::sim::Action{0.6, 0.07, false});
    w.step(a, 1.0);
  }
  return w;
}
}  // namespace

TEST_CASE("check names the problem of a bad state", "[policy]") {
  policy::RobotState s;
  s.neighbours = {{1, 1, 0, 0, 0.5}};
  std::string msg;
  CHECK(policy::check(s, 3, &msg) == policy::Status::kOk);
  CHECK(msg.empty());
  policy::RobotState b = s;
  b.heading_rad = std::numeric_limits<double>::quiet_NaN();
  CHECK(policy::check(b, 3, &msg) == policy::Status::kNonFinite);
  CHECK(msg.find("heading_rad") != std::string::npos);
  b = s;
  b.pref_speed_mps = -1;
  CHECK(policy::check(b, 3, &msg) == policy::Status::kOutOfRange);
  CHECK(msg.find("pref_speed_mps") != std::string::npos);
  b = s;
  b.neighbours[0].radius_m = -0.1;
  CHECK(policy::check(b, 3, &msg) == policy::Status::kOutOfRange);
  b = s;
  b.neighbours.assign(4, {1, 1, 0, 0, 0.5});
  CHECK(policy::check(b, 3, &msg) == policy::Status::kNeighboursTruncated);
  CHECK(msg.find("kept the nearest 3") != std::string::npos);
  b.neighbours.assign(policy::kMaxNeighboursAccepted + 1, {1, 1, 0, 0, 0.5});
  CHECK(policy::check(b, 3, &msg) == policy::Status::kBadSize);
  CHECK(std::string(policy::status_name(policy::Status::kUnknownModel)) == "unknown_model");
}

TEST_CASE("policy decisions equal the demo's SnnPolicy and a batch equals single calls", "[policy]") {
  policy::Policy p = policy::Policy::from_checkpoint(kModel.string());
  casrl::rl::LoadedActor loaded = casrl::rl::load_actor(kModel);
  CHECK(p.version() == loaded.update);
  CHECK(p.model_id().rfind(p.encoder() + "-", 0) == 0);
  casrl::rl::SnnPolicy demo(std::move(loaded.actor), casrl::rl::SnnPolicyOptions{});
  for (int steps : {0, 4, 11}) {
    const casrl::sim::World w = circle_world(6, steps);
    std::vector<int> ids = {0, 1, 2, 3, 4, 5};
    std::vector<casrl::sim::Action> want(6);
    demo.decide(w, ids, want);
    std::vector<policy::RobotState> states;
    for (int i = 0; i < 6; ++i) states.push_back(policy::state_of(w, i));
    std::vector<policy::Decision> batch(6);
    p.act(states, batch);
    for (int i = 0; i < 6; ++i) {
      const policy::Decision one = p.act(states[static_cast<std::size_t>(i)]);
      CAPTURE(steps, i);
      CHECK(batch[static_cast<std::size_t>(i)].status == policy::Status::kOk);
      CHECK(one.action == batch[static_cast<std::size_t>(i)].action);
      CHECK(one.speed_mps == want[static_cast<std::size_t>(i)].speed_mps);
      CHECK(one.dheading_rad == want[static_cast<std::size_t>(i)].dheading_rad);
    }
  }
  // A refused state in a batch does not disturb the others.
  const casrl::sim::World w = circle_world(4, 2);
  std::vector<policy::RobotState> states = {policy::state_of(w, 0), policy::state_of(w, 1)};
  states[0].radius_m = std::numeric_limits<double>::infinity();
  std::vector<policy::Decision> out(2);
  p.act(states, out);
  CHECK(out[0].status == policy::Status::kNonFinite);
  CHECK(out[0].action == -1);
  CHECK(out[1].action == p.act(states[1]).action);
}

TEST_CASE("too many neighbours: the nearest are kept, as the simulator observes with a sensing limit", "[policy]") {
  policy::Options two;
  two.max_neighbours = 2;
  policy::Policy p = policy::Policy::from_checkpoint(kModel.string(), two);
  casrl::rl::LoadedActor loaded = casrl::rl::load_actor(kModel);
  casrl::rl::SnnPolicyOptions o;
  o.max_others = 2;
  casrl::rl::SnnPolicy sim_policy(std::move(loaded.actor), o);
  const casrl::sim::World w = circle_world(6, 5);
  std::vector<int> ids = {0, 1, 2, 3, 4, 5};
  std::vector<casrl::sim::Action> want(6);
  sim_policy.decide(w, ids, want);
  for (int i = 0; i < 6; ++i) {
    policy::RobotState s = policy::state_of(w, i);
    std::reverse(s.neighbours.begin(), s.neighbours.end());  // the order a robot lists them in does not matter
    const policy::Decision d = p.act(s);
    CHECK(d.status == policy::Status::kNeighboursTruncated);
    CHECK(d.neighbours_used == 2);
    CHECK(d.speed_mps == want[static_cast<std::size_t>(i)].speed_mps);
    CHECK(d.dheading_rad == want[static_cast<std::size_t>(i)].dheading_rad);
  }
}

TEST_CASE("a state with an absurd heading is answered instead of hanging the server", "[policy]") {
  // The act_request fuzz target's first find (tests/fuzz/regressions/act_request-huge-heading): a request whose
  // heading_rad is 4.46e283 made sim::wrap_angle loop forever (a 2*pi step no longer changes such a double), so
  // the policy server's batch thread hung. The same request as that input, decoded: agent 0 of a 4-agent circle.
  policy::Policy p = policy::Policy::from_checkpoint(kModel.string());
  policy::RobotState s = policy::state_of(circle_world(4, 3), 0);
  for (double heading : {4.4610507919081835e+283, -1e300, 1e17, 123456789.0}) {
    s.heading_rad = heading;
    const policy::Decision d = p.act(s);
    INFO(heading);
    CHECK(d.status == policy::Status::kOk);
    CHECK(d.action >= 0);
    CHECK(d.action <= 10);
    CHECK(std::isfinite(d.dheading_rad));
  }
  // The reduction agrees with the loop where the loop works.
  s.heading_rad = 123456.7;
  const policy::Decision a = p.act(s);
  s.heading_rad = casrl::sim::wrap_angle(123456.7);
  CHECK(p.act(s).action == a.action);
}

TEST_CASE("a missing or corrupt checkpoint is an error naming the file", "[policy]") {
  CHECK_THROWS_WITH(policy::Policy::from_checkpoint("/nonexistent/x.ckpt"), Catch::Contains("/nonexistent/x.ckpt"));
  CHECK_THROWS_WITH(policy::Policy::from_checkpoint_bytes("CASRLCKPgarbage", "bytes.ckpt"), Catch::Contains("bytes.ckpt"));
}

TEST_CASE("a large batch decides exactly like single calls in one batched forward", "[policy]") {
  policy::Policy p = policy::Policy::from_checkpoint(kModel.string());
  for (int steps : {0, 6}) {
    const casrl::sim::World w = circle_world(12, steps);
    std::vector<policy::RobotState> states;
    for (int i = 0; i < 12; ++i) {
      states.push_back(policy::state_of(w, i));
      states.back().sample = i % 2 == 1;  // sampled decisions expose any difference in the probabilities too
      states.back().seed = static_cast<std::uint64_t>(7 * i + steps);
    }
    std::vector<policy::Decision> batch(states.size());
    p.act(states, batch);  // 12 x 9 observed neighbours in one forward: both product kernels run
    for (std::size_t i = 0; i < states.size(); ++i) {
      const policy::Decision one = p.act(states[i]);
      CAPTURE(steps, i);
      CHECK(batch[i].neighbours_used == p.max_neighbours());
      CHECK(one.action == batch[i].action);
      CHECK(one.dheading_rad == batch[i].dheading_rad);
    }
  }
}
