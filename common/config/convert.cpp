// Conversions to the library configs (snn, sim) and the schedules (values by update).
#include "config/config.h"

#include "core/error.h"

namespace casrl::config {

namespace pb = google::protobuf;

snn::ActorConfig actor_config(const TrainConfig& cfg) {
  const auto& a = cfg.actor();
  snn::ActorConfig c;
  c.emb = a.emb();
  c.heads = a.heads();
  c.head_dim = a.head_dim();
  c.mlp_hidden = a.mlp_hidden();
  c.atf = a.atf();
  c.host_hidden = a.host_hidden();
  c.fc2 = a.fc2();
  c.T = a.time_steps();
  c.freeze_spike_mlp = a.freeze_spike_mlp();
  c.gate_bias = a.gate_bias();
  return c;
}

snn::CriticConfig critic_config(const TrainConfig& cfg) {
  const auto& k = cfg.critic();
  snn::CriticConfig c;
  c.emb = k.emb();
  c.heads = k.heads();
  c.head_dim = k.head_dim();
  c.mlp_hidden = k.mlp_hidden();
  c.fc1 = k.fc1();
  c.fc2 = k.fc2();
  return c;
}

sim::ScenarioConfig scenario_config(const TrainConfig& cfg, int max_agents) {
  const auto& s = cfg.scenario();
  sim::ScenarioConfig c;
  c.family = sim::parse_family(s.family());
  c.p_swap = s.p_swap();
  c.p_circle = s.p_circle();
  c.min_agents = s.min_agents();
  c.max_agents = max_agents;
  c.agent_count_exponent = s.agent_count_exponent();
  c.greedy_learning_share = s.greedy_learning_share();
  c.min_speed_mps = s.min_speed_mps();
  c.max_speed_mps = s.max_speed_mps();
  c.min_radius_m = s.min_radius_m();
  c.max_radius_m = s.max_radius_m();
  c.random_heading = s.random_heading();
  c.mix.noncooperative = s.mix().noncooperative();
  c.mix.learning = s.mix().learning();
  c.mix.static_ = s.mix().static_agents();
  c.mix.greedy = s.mix().greedy();
  return c;
}

sim::WorldConfig world_config(const TrainConfig& cfg) {
  sim::WorldConfig c;
  c.dt_s = cfg.world().dt_s();
  c.max_time_ratio = cfg.world().max_time_ratio();
  c.omega_c = cfg.world().omega_c();
  c.end_when_all_agents_done = false;  // training: game over once every learning agent is done
  return c;
}

void fold_entropy_coef(TrainConfig& cfg) {
  PpoConfig* p = cfg.mutable_ppo();
  if (!p->has_entropy_coef()) return;
  p->clear_entropy();
  ScheduleStep* s = p->add_entropy();
  s->set_from_update(0);
  s->set_value(p->entropy_coef());
  p->clear_entropy_coef();
}

double schedule_at(const pb::RepeatedPtrField<ScheduleStep>& steps, std::int64_t update) {
  if (steps.empty()) throw UsageError("empty schedule");
  double v = steps[0].value();
  for (const auto& s : steps) {
    if (s.from_update() > update) break;
    v = s.value();
  }
  return v;
}

int max_agents_at(const TrainConfig& cfg, std::int64_t update) {
  if (cfg.curriculum().empty()) throw UsageError("empty curriculum");
  int n = cfg.curriculum(0).max_agents();
  for (const auto& s : cfg.curriculum()) {
    if (s.from_update() > update) break;
    n = s.max_agents();
  }
  return n;
}

}  // namespace casrl::config
