// Replay memory (FIFO of spec §7.2), GAE, and the in-process weight source.
#include <catch2/catch.hpp>

#include <cmath>

#include "rl/experience.h"

namespace rl = casrl::rl;

namespace {
rl::Transition tr(float reward, float value, int action = 0) {
  rl::Transition t;
  t.reward = reward;
  t.value = value;
  t.action = action;
  return t;
}
}  // namespace

TEST_CASE("GAE matches the recursion by hand", "[rl][gae]") {
  std::vector<rl::Transition> s = {tr(1.0f, 0.5f), tr(0.0f, 0.25f), tr(-1.0f, 0.75f)};
  const double g = 0.9, l = 0.8;
  const float boot = 0.4f;
  rl::compute_gae(s, boot, g, l);
  const double d2 = -1.0 + g * 0.4 - 0.75;
  const double d1 = 0.0 + g * 0.75 - 0.25;
  const double d0 = 1.0 + g * 0.25 - 0.5;
  const double a2 = d2, a1 = d1 + g * l * a2, a0 = d0 + g * l * a1;
  CHECK(s[2].adv == Approx(a2));
  CHECK(s[1].adv == Approx(a1));
  CHECK(s[0].adv == Approx(a0));
  CHECK(s[0].ret == Approx(a0 + 0.5));
  CHECK(s[2].ret == Approx(a2 + 0.75));
}

TEST_CASE("a terminal segment bootstraps from zero", "[rl][gae]") {
  std::vector<rl::Transition> s = {tr(1.0f, 0.3f)};
  rl::compute_gae(s, 0.0f, 0.99, 0.95);
  CHECK(s[0].adv == Approx(0.7));
  CHECK(s[0].ret == Approx(1.0));
}

TEST_CASE("replay memory is a FIFO that drops the oldest transitions", "[rl][memory]") {
  rl::ReplayMemory mem(3);
  rl::Segment seg;
  for (int i = 0; i < 5; ++i) seg.steps.push_back(tr(0, 0, i));
  mem.push(std::move(seg));
  REQUIRE(mem.size() == 3);
  CHECK(mem.full());
  CHECK(mem.dropped() == 2);
  CHECK(mem.data()[0].action == 2);
  CHECK(mem.data()[2].action == 4);
  mem.clear();
  CHECK(mem.size() == 0);
}

TEST_CASE("in-process weights hand out only newer versions", "[rl][weights]") {
  casrl::snn::ParamSet<float> a, c;
  a.add("w", {2}, 0, 0);
  c.add("v", {1}, 0, 0);
  a[0].value = {1.0f, 2.0f};
  rl::InProcessWeights src;
  rl::Weights w;
  CHECK_FALSE(src.fetch(-1, w));
  src.publish(3, a, c);
  REQUIRE(src.fetch(-1, w));
  CHECK(w.version == 3);
  CHECK(w.actor[0].value[1] == 2.0f);
  CHECK_FALSE(src.fetch(3, w));
  a[0].value = {5.0f, 6.0f};
  src.publish(4, a, c);
  REQUIRE(src.fetch(3, w));
  CHECK(w.actor[0].value[0] == 5.0f);
}
