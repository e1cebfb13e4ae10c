#pragma once
// Training configuration: presets, protobuf text files layered on a preset, command-line overrides, validation,
// and the conversions to the library configs (snn / sim). The schema is casrl.proto (TrainConfig).
#include <cstdint>
#include <string>
#include <vector>

#include "config/casrl.pb.h"
#include "sim/scenario.h"
#include "sim/world.h"
#include "snn/config.h"

namespace casrl::config {

// "paper" (spec §6.5 widths, §7.1 PPO), "cpu" (same method, reduced widths), "cpu-wide" (cpu at twice the widths),
// "cpu-wide-tune" (a cpu-wide checkpoint continued at a low lr), "cpu-wide-greedy" (cpu-wide-tune at 2e-5 with
// greedy-learning scenarios), "tiny" (CI smoke training). Throws UsageError listing the presets for an unknown name.
TrainConfig preset(const std::string& name);
std::vector<std::string> preset_names();
// The names for a help text: "paper | cpu | cpu-wide | cpu-wide-tune | cpu-wide-greedy | tiny".
std::string preset_choices();

// preset, then the text file (if any), then each "key=value" override; validated.
TrainConfig compose(const std::string& preset_name, const std::string& file, const std::vector<std::string>& overrides);

// Parses protobuf text format. Unknown fields and bad values throw UsageError "source:line:col: message".
TrainConfig parse_text(const std::string& text, const std::string& source);
// Reads and parses a file (InputError when missing / unreadable, UsageError for its contents).
TrainConfig load_file(const std::string& path);
// Applies a text file on top of `base`: every field the text sets overwrites the base value (also when it sets a
// default such as 0 or false); repeated fields the text sets replace the base list entirely.
void merge_text(TrainConfig& base, const std::string& text, const std::string& source);
void merge_file(TrainConfig& base, const std::string& path);

// One "key=value" assignment on a dotted path, e.g. "ppo.epochs=4", "actor.encoder=atf_only",
// "ppo.lr=0:3e-4,2000:1e-4", "curriculum=0:4,3000:10". A message value may be given in text format:
// "scenario.mix={learning: 1}". Throws UsageError for an unknown key or a value that does not parse.
void apply_override(TrainConfig& cfg, const std::string& assignment);

// A layer that sets the single ppo.entropy_coef (a file, --set ppo.entropy_coef=X, a checkpoint of schema 1) means
// a constant coefficient: ppo.entropy becomes [{0, X}] and entropy_coef is cleared. Every layer applies it.
void fold_entropy_coef(TrainConfig& cfg);

// Throws UsageError naming the key, e.g. "ppo.gamma = 1.5 is out of range (0, 1]".
void validate(const TrainConfig& cfg);

// Protobuf text format, one field per line (what `casrl train` prints and saves in the run folder).
std::string to_text(const TrainConfig& cfg);

// Conversions to the library configs.
snn::ActorConfig actor_config(const TrainConfig& cfg);
snn::CriticConfig critic_config(const TrainConfig& cfg);
sim::ScenarioConfig scenario_config(const TrainConfig& cfg, int max_agents);
sim::WorldConfig world_config(const TrainConfig& cfg);  // training: game over when every learning agent is done

// Value of a step schedule at `update` (the last step with from_update <= update; the first step before it).
// Throws UsageError for an empty schedule.
double schedule_at(const google::protobuf::RepeatedPtrField<ScheduleStep>& steps, std::int64_t update);
int max_agents_at(const TrainConfig& cfg, std::int64_t update);

// FNV-1a 64 over the deterministic serialization of everything that changes the math: excludes preset (a label),
// updates, checkpoint_every, threads, eval_episodes and eval_every.
std::uint64_t config_hash(const TrainConfig& cfg);
// The differences of two configurations in what config_hash covers, one "modified: ppo.lr[3].value: 2e-05 -> 1e-05"
// entry per field, joined by "; " (empty: the same method).
std::string method_difference(const TrainConfig& a, const TrainConfig& b);
// The preset whose method (what config_hash covers, the seed aside) is exactly cfg's, or "" if none is: a run
// started as "--preset cpu --set <cpu-wide's widths and lr>" is labelled "cpu" but has cpu-wide's method.
std::string preset_with_method(const TrainConfig& cfg);
std::string hash_string(std::uint64_t hash);  // 16 hex digits

}  // namespace casrl::config
