#pragma once
// Scenario generators: the training distribution of spec §1.9 (random / circle / swap, agent-count, radius and
// speed distributions, random initial heading, the policy mix) and demo formations like the paper's Fig. 5.
// Every draw comes from the caller's seeded stream, so a scenario can be regenerated exactly.
#include <string>
#include <vector>

#include "core/rng.h"
#include "sim/world.h"

namespace casrl::sim {

// kGreedy: the shared policy's arg-max, not trained on (the rollout decides it; PolicyMix::greedy).
enum class AgentRole { kLearning, kNonCooperative, kStatic, kGreedy };
enum class ScenarioKind { kRandom, kCircle, kSwap };
// Which kinds a generator may draw: the paper's mix, or one kind only.
enum class ScenarioFamily { kMixed, kRandom, kCircle, kSwap };

const char* to_string(ScenarioKind k);
const char* to_string(ScenarioFamily f);
// The registry of family names, in enum order: "mixed", "random", "circle", "swap" (config, codec and CLI use it).
const std::vector<std::string>& scenario_family_names();
// Parses one of scenario_family_names(); throws UsageError listing them otherwise.
ScenarioFamily parse_family(const std::string& s);

struct PolicyMix {
  double noncooperative = 0.05;
  double learning = 0.90;
  double static_ = 0.05;
  double greedy = 0.0;
};

struct ScenarioConfig {
  ScenarioFamily family = ScenarioFamily::kMixed;
  double p_swap = 0.15;    // u < p_swap -> swap
  double p_circle = 0.15;  // p_swap < u < p_swap + p_circle -> circle, else random
  int min_agents = 2;
  int max_agents = 4;  // 4 in stage 1, 10 in stage 2
  // P(N = n) ~ n^-agent_count_exponent: 0 is uniform per scenario (spec), 1 uniform per agent-step.
  double agent_count_exponent = 0.0;
  double min_speed_mps = 0.5, max_speed_mps = 2.0;  // v_pref = max of two uniform draws
  double min_radius_m = 0.2, max_radius_m = 0.8;
  double clearance_m = 0.2;  // extra clearance of the rejection tests
  bool random_heading = true;  // U(-pi, pi) in training; false: face the goal
  PolicyMix mix;
  // P(a scenario's learning agents act with the arg-max and are still trained on); 0 in the paper.
  double greedy_learning_share = 0.0;
};

struct Scenario {
  ScenarioKind kind = ScenarioKind::kRandom;
  std::vector<AgentSpec> agents;  // `learning` is set from the roles
  std::vector<AgentRole> roles;
  bool greedy_learning = false;  // the learning agents take the arg-max (ScenarioConfig::greedy_learning_share)
};

Scenario generate_training_scenario(const ScenarioConfig& cfg, SplitMix64& rng);
// The agent count of a training scenario: one draw from `rng` (uniform_int when the exponent is 0).
int draw_agent_count(const ScenarioConfig& cfg, SplitMix64& rng);

// True when agents moving straight at constant speed from start to goal (each stopping there) never come
// closer than `clearance_m` centre to centre (the reference's if_permitStraightLineSoln).
bool straight_lines_conflict_free(const AgentSpec& a, const AgentSpec& b, double clearance_m);

// Demo formations (all agents face their goals, at rest):
// N agents evenly spaced on a circle of radius `circle_radius_m`, each going to the antipode.
std::vector<AgentSpec> demo_circle(int n, double circle_radius_m, double pref_speed_mps = 1.0,
                                   double radius_m = 0.5);
// `pairs` pairs side by side, each pair swapping its two positions `gap_m` apart along x.
std::vector<AgentSpec> demo_pair_swaps(int pairs, double gap_m = 6.0, double spacing_m = 2.0,
                                       double pref_speed_mps = 1.0, double radius_m = 0.5);

}  // namespace casrl::sim
