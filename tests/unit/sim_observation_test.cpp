// Observation builder (spec §1.6, §1.7, §3): goal-aligned frame, closest-first sort with its tie rule,
// the 7-vector layout (observed rows only) and normalisation.
#include <catch2/catch.hpp>

#include <cmath>

#include "sim/observation.h"
#include "../support/agents.h"
#include "sim/world.h"
#include "core/error.h"

namespace sim = casrl::sim;
using casrl::testing::agent;

TEST_CASE("other agents are expressed in the host's goal-aligned frame", "[obs]") {
  sim::World w;
  // Host at origin heading to +y: the frame's x axis is +y, its y axis is -x.
  sim::AgentSpec specs[2] = {agent(0, 0, 0, 10, 0.4), agent(-2, 3, -2, -5, 0.3)};
  w.reset(specs);
  sim::RawObservation o;
  sim::observe(w, 0, 1, o);
  REQUIRE(o.num_others == 1);
  CHECK(o.others[0] == Approx(3.0));                        // p_par
  CHECK(o.others[1] == Approx(2.0));                        // p_orth (rotated +90 deg: -x -> +)
  CHECK(o.others[4] == Approx(0.3));                        // r_o
  CHECK(o.others[5] == Approx(0.7));                        // r_h + r_o
  CHECK(o.others[6] == Approx(std::sqrt(13.0) - 0.7));      // surface distance
  CHECK(o.host[0] == Approx(10.0));
  CHECK(o.host[1] == Approx(0.0).margin(1e-15));
}

TEST_CASE("velocities are the other agent's absolute velocity in the host frame", "[obs]") {
  sim::World w;
  sim::AgentSpec specs[2] = {agent(0, 0, 10, 0), agent(0, 3, 0, 10)};
  w.reset(specs);
  const sim::Action acts[2] = {{0.0, 0.0, false}, {1.0, 0.0, false}};
  w.step(acts, 0.0);
  sim::RawObservation o;
  sim::observe(w, 0, 1, o);
  CHECK(o.others[2] == Approx(0.0).margin(1e-12));  // v_par
  CHECK(o.others[3] == Approx(1.0));               // v_orth (moving +y = host's left)
}

TEST_CASE("others are sorted closest first by surface distance rounded to 1 cm, ties by p_orth", "[obs]") {
  sim::World w;
  // Two others at the same surface distance (2.0 m) on the left and right; then a far one.
  sim::AgentSpec specs[4] = {agent(0, 0, 10, 0), agent(0, 3, 0, 9), agent(0, -3.004, 0, -9),
                             agent(8, 0, 9, 0)};
  w.reset(specs);
  sim::RawObservation o;
  sim::observe(w, 0, 3, o);
  REQUIRE(o.num_others == 3);
  // Distances 2.0 and 2.004 both round to 2.0: the tie goes to the smaller p_orth (the right side, -3.004).
  CHECK(o.others[1] == Approx(-3.004));
  CHECK(o.others[7 + 1] == Approx(3.0));
  CHECK(o.others[14 + 0] == Approx(8.0));
}

TEST_CASE("a real distance difference beats p_orth", "[obs]") {
  sim::World w;
  sim::AgentSpec specs[3] = {agent(0, 0, 10, 0), agent(0, 3, 0, 9), agent(0, -3.02, 0, -9)};
  w.reset(specs);
  sim::RawObservation o;
  sim::observe(w, 0, 2, o);
  CHECK(o.others[1] == Approx(3.0));  // 2.00 < 2.02
}

TEST_CASE("only observed rows are kept, and the reference's padding row normalises to (-2,-2,0,0,-0.5,0,9)", "[obs]") {
  sim::World w;
  sim::AgentSpec specs[2] = {agent(0, 0, 10, 0), agent(0, 3, 0, 9)};
  w.reset(specs);
  sim::RawObservation o;
  sim::observe(w, 0, 3, o);
  CHECK(o.num_others == 1);
  CHECK(o.others.size() == 7);  // no padding rows
  sim::RawObservation pad;
  pad.num_others = 1;
  pad.others.assign(sim::kPadRow, sim::kPadRow + 7);
  for (auto p : {sim::NormPrecision::kTrain, sim::NormPrecision::kEval}) {
    sim::NetInput in;
    sim::normalize(o, p, in);
    CHECK(in.n == 1);
    CHECK(in.others.size() == 7);
    sim::normalize(pad, p, in);
    const float expect[7] = {-2, -2, 0, 0, -0.5f, 0, 9};
    for (int f = 0; f < 7; ++f) CHECK(in.others[static_cast<std::size_t>(f)] == expect[f]);
  }
  // The span form writes into exactly the rows it is given.
  float host[4];
  std::vector<float> rows(14);
  CHECK_THROWS_AS(sim::normalize(o, sim::NormPrecision::kTrain, host, rows), casrl::Error);
}

TEST_CASE("observation keeps only the closest max_others agents", "[obs]") {
  sim::World w;
  sim::AgentSpec specs[4] = {agent(0, 0, 10, 0), agent(5, 0, 5, 9), agent(2, 0, 2, 9), agent(9, 0, 9, 9)};
  w.reset(specs);
  sim::RawObservation o;
  sim::observe(w, 0, 2, o);
  CHECK(o.num_others == 2);
  CHECK(o.others[0] == Approx(2.0));
  CHECK(o.others[7] == Approx(5.0));
}

TEST_CASE("normalisation uses the legacy statistics and 3.14, not pi", "[obs]") {
  sim::RawObservation o;
  o.host[0] = 5.0;
  o.host[1] = 3.14;
  o.host[2] = 1.5;
  o.host[3] = 0.7;
  o.num_others = 1;
  o.others = {5.0, -10.0, 0.5, -0.5, 0.6, 1.0, 3.0};
  sim::NetInput in;
  sim::normalize(o, sim::NormPrecision::kEval, in);
  CHECK(in.host[0] == Approx(1.0));
  CHECK(in.host[1] == Approx(1.0));
  CHECK(in.host[2] == Approx(0.5));
  CHECK(in.host[3] == Approx(0.2));
  const float expect[7] = {1.0f, -2.0f, 0.5f, -0.5f, 0.1f, 0.2f, 2.0f};
  for (int f = 0; f < 7; ++f) CHECK(in.others[static_cast<std::size_t>(f)] == Approx(expect[f]));
}
