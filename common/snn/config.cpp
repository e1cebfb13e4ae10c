#include "snn/config.h"

#include "core/error.h"

namespace casrl::snn {

ActorConfig actor_preset(const std::string& name) {
  ActorConfig c;
  if (name == "paper") return c;
  // The widths of the training preset "cpu" (common/config builds it from these), the ones
  // models/casrl-cpu-64wide.ckpt was trained with; the preset "cpu-wide" doubles them.
  if (name == "cpu") {
    c.emb = 64;
    c.heads = 4;
    c.head_dim = 16;
    c.mlp_hidden = 64;
    c.atf = 64;
    c.host_hidden = 16;
    c.fc2 = 64;
    return c;
  }
  throw UsageError("unknown actor preset '" + name + "' (expected paper or cpu)");
}

CriticConfig critic_preset(const std::string& name) {
  CriticConfig c;
  if (name == "paper") return c;
  if (name == "cpu") {
    c.emb = 64;
    c.heads = 4;
    c.head_dim = 16;
    c.mlp_hidden = 64;
    c.fc1 = 64;
    c.fc2 = 32;
    return c;
  }
  throw UsageError("unknown critic preset '" + name + "' (expected paper or cpu)");
}

namespace {
void positive(int v, const char* what) {
  if (v <= 0) throw UsageError(std::string("network width ") + what + " must be positive, got " + std::to_string(v));
}
}  // namespace

void validate(const ActorConfig& c) {
  positive(c.emb, "actor.emb");
  positive(c.heads, "actor.heads");
  positive(c.head_dim, "actor.head_dim");
  positive(c.mlp_hidden, "actor.mlp_hidden");
  positive(c.atf, "actor.atf");
  positive(c.host_hidden, "actor.host_hidden");
  positive(c.fc2, "actor.fc2");
  positive(c.n_actions, "actor.n_actions");
  positive(c.T, "actor.T");
}

void validate(const CriticConfig& c) {
  positive(c.emb, "critic.emb");
  positive(c.heads, "critic.heads");
  positive(c.head_dim, "critic.head_dim");
  positive(c.mlp_hidden, "critic.mlp_hidden");
  positive(c.fc1, "critic.fc1");
  positive(c.fc2, "critic.fc2");
}

}  // namespace casrl::snn
