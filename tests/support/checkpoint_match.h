#pragma once
// Two checkpoints hold the same training state bit for bit: every network tensor, the Adam state and the rollout
// state (the exact-resume tests: a run resumed part way against the same run in one go).
#include <catch2/catch.hpp>

#include "config/checkpoint.h"

namespace casrl::testing {

inline void check_same_training_state(const config::Checkpoint& a, const config::Checkpoint& b) {
  CHECK(a.update() == b.update());
  REQUIRE(a.actor_size() == b.actor_size());
  for (int i = 0; i < a.actor_size(); ++i) {
    INFO("actor tensor " << a.actor(i).name());
    CHECK(a.actor(i).data() == b.actor(i).data());
  }
  REQUIRE(a.critic_size() == b.critic_size());
  for (int i = 0; i < a.critic_size(); ++i) {
    INFO("critic tensor " << a.critic(i).name());
    CHECK(a.critic(i).data() == b.critic(i).data());
  }
  CHECK(a.adam().step() == b.adam().step());
  REQUIRE(a.adam().m_size() == b.adam().m_size());
  REQUIRE(a.adam().v_size() == b.adam().v_size());
  for (int i = 0; i < a.adam().m_size(); ++i) CHECK(a.adam().m(i).data() == b.adam().m(i).data());
  for (int i = 0; i < a.adam().v_size(); ++i) CHECK(a.adam().v(i).data() == b.adam().v(i).data());
  CHECK(a.rollout_state() == b.rollout_state());
}

}  // namespace casrl::testing
