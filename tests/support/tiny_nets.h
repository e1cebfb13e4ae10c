#pragma once
// The smallest actor and critic widths the rl unit tests train and roll out with (one place for both tests).
#include "snn/config.h"

namespace casrl::testing {

inline snn::ActorConfig tiny_actor() {
  snn::ActorConfig a;
  a.emb = 8;
  a.heads = 2;
  a.head_dim = 4;
  a.mlp_hidden = 8;
  a.atf = 8;
  a.host_hidden = 4;
  a.fc2 = 8;
  return a;
}

// Small but not tiny widths, with a gate bias that lets the z gate fire so both gate paths are exercised (the
// actor's gradient tests and the fast actor's agreement tests).
inline snn::ActorConfig small_gated_actor() {
  snn::ActorConfig c;
  c.emb = 24;
  c.heads = 3;
  c.head_dim = 5;
  c.mlp_hidden = 20;
  c.atf = 18;
  c.host_hidden = 6;
  c.fc2 = 14;
  c.T = 4;
  c.gate_bias = 0.5;
  return c;
}

inline snn::CriticConfig tiny_critic() {
  snn::CriticConfig c;
  c.emb = 8;
  c.heads = 2;
  c.head_dim = 4;
  c.mlp_hidden = 8;
  c.fc1 = 8;
  c.fc2 = 4;
  return c;
}

}  // namespace casrl::testing
