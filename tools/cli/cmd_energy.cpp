// `casrl energy`: spike rates and the AC/MAC energy estimate of a spiking actor checkpoint against the GTr DNN of
// the same widths (spec §8, decision D11), over evaluation episodes of the 500-case sets.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <sstream>

#include "commands.h"
#include "config/config.h"
#include "core/error.h"
#include "core/fs.h"
#include "eval/harness.h"
#include "rl/energy.h"
#include "rl/trainer.h"

namespace casrl::cli {

namespace fs = std::filesystem;

namespace {

struct EnergyArgs {
  std::string policy;
  std::string agents = "2,4,10";
  int cases = 100;
  std::string protocol = "table1";
  std::string testcases;
  std::string out;
};

std::vector<int> parse_agents(const std::string& s) {
  std::vector<int> out = parse_int_list(s, "--agents");
  for (int v : out) {
    if (v < 2) throw UsageError(fmt::format("--agents: N must be at least 2, got {}", v));
  }
  return out;
}

void run_energy(const EnergyArgs& a) {
  if (a.policy.rfind("ckpt:", 0) != 0 || a.policy.size() == 5) {
    throw UsageError("--policy must be ckpt:PATH (energy needs a spiking actor checkpoint; scripted policies such as "
                     "orca have no spikes), got '" + a.policy + "'");
  }
  if (a.cases < 1) throw UsageError(fmt::format("--cases must be at least 1, got {}", a.cases));
  const eval::Protocol protocol = eval::parse_protocol(a.protocol);
  const std::vector<int> ns = parse_agents(a.agents);
  const fs::path ckpt = a.policy.substr(5);
  if (!fs::exists(ckpt)) throw InputError(fmt::format("checkpoint {} does not exist", ckpt.string()));
  rl::LoadedActor loaded = rl::load_actor(ckpt);
  rl::require_energy_encoder(loaded.actor->encoder());
  const snn::ActorConfig acfg = config::actor_config(loaded.config);

  // Every input and the output folder are checked before any episode runs.
  const fs::path tc_dir = a.testcases.empty() ? shared_dir() / "data" / "testcases" : fs::path(a.testcases);
  std::vector<std::vector<sim::TestCase>> sets;
  for (int n : ns) {
    const fs::path p = sim::test_case_path(tc_dir, n);
    if (!fs::exists(p)) throw InputError(fmt::format("no test cases for N = {}: {} does not exist", n, p.string()));
    sets.push_back(sim::load_test_cases(p));
    if (sets.back().empty() || sets.back().front().agents.size() != static_cast<std::size_t>(n)) {
      throw InputError(fmt::format("{} does not hold cases of {} agents", p.string(), n));
    }
  }
  if (!a.out.empty()) {
    const fs::path parent = fs::path(a.out).parent_path();
    ensure_writable_dir(parent.empty() ? fs::path(".") : parent);
  }
  spdlog::info("energy {}: {} actor from update {}", a.policy, loaded.actor->encoder(), loaded.update);

  const rl::EpisodeRunner runner = [protocol](const sim::TestCase& tc, sim::Policy& p) {
    eval::run_case(tc, p, protocol);
  };
  rl::SpikeTotals all;
  std::string per_n = "Per N (SNN / DNN pJ per decision)\n";
  per_n += fmt::format("  {:>3} {:>6} {:>10} {:>14} {:>14} {:>8}\n", "N", "cases", "decisions", "SNN pJ", "DNN pJ",
                       "SNN/DNN");
  for (std::size_t si = 0; si < ns.size(); ++si) {
    const auto& cases = sets[si];
    const int used = std::min(a.cases, static_cast<int>(cases.size()));
    spdlog::info("energy N={}: running {} cases", ns[si], used);
    const rl::SpikeTotals t = rl::collect_spikes(*loaded.actor, cases, used, runner);
    const rl::EnergyReport r = rl::energy_report(acfg, t);
    per_n += fmt::format("  {:>3} {:>6} {:>10} {:>14.1f} {:>14.1f} {:>7.1f}%\n", ns[si], used, r.decisions,
                         r.snn_pj_per_decision(), r.dnn_pj_per_decision(), 100.0 * r.ratio());
    all.add(t);
  }
  const rl::EnergyReport r = rl::energy_report(acfg, all);
  const std::string title =
      fmt::format("casrl energy | policy {} (update {}) | protocol {} | N = {} | first {} cases each | greedy, every "
                  "agent on the policy\nAC {} pJ, MAC {} pJ",
                  a.policy, loaded.update, eval::to_string(protocol), a.agents, a.cases, r.costs.ac_pj, r.costs.mac_pj);
  std::string text = rl::format_energy_report(r, title);
  // The per-N block goes right after the totals, before the variants.
  const std::size_t at = text.find("\nOther conventions");
  text.insert(at == std::string::npos ? text.size() : at + 1, per_n + "\n");
  fmt::print("{}", text);
  if (!a.out.empty()) {
    write_file_atomic(a.out, text);
    spdlog::info("wrote {}", a.out);
  }
}

}  // namespace

void add_energy_command(CLI::App& app) {
  auto args = std::make_shared<EnergyArgs>();
  CLI::App* sub = app.add_subcommand(
      "energy", "Spike rates and AC/MAC energy of a spiking actor vs the GTr DNN of the same widths (spec 8)");
  sub->add_option("--policy", args->policy, "ckpt:PATH (a spikegtr_atf actor checkpoint)")->required();
  sub->add_option("--agents", args->agents, "Comma-separated agent counts")->capture_default_str();
  sub->add_option("--cases", args->cases, "First this many test cases of each N")->capture_default_str();
  sub->add_option("--protocol", args->protocol, "table1 (10x time budget) | paper-casrl (5x)")->capture_default_str();
  sub->add_option("--testcases", args->testcases, "Folder holding agents_NN.csv (default: shared/data/testcases)");
  sub->add_option("--out", args->out, "Also write the report to this file (atomically)");
  sub->callback([args] { run_energy(*args); });
}

}  // namespace casrl::cli
