// `casrl eval`: the Table I harness over the 500-case sets.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <sstream>

#include "commands.h"
#include "core/error.h"
#include "core/fs.h"
#include "eval/harness.h"
#include "eval/metrics.h"
#include "eval/paper.h"
#include "eval/svg.h"
#include "config/config.h"
#include "rl/snn_policy.h"
#include "rl/trainer.h"
#include "sim/action.h"

namespace casrl::cli {

namespace fs = std::filesystem;

namespace {

struct EvalArgs {
  std::string policy = "orca";
  std::string agents = "2,3,4,6,8,10";
  std::string protocol = "table1";
  std::string out = "eval_out";
  std::string svg_dir;
  std::string cases;
  std::string testcases;
  int threads = 0;
  std::string actions = "greedy";
  std::uint64_t seed = 1;
  bool explain_stuck = false;
};

ActionChoice parse_actions(const EvalArgs& a) {
  if (a.actions != "greedy" && a.actions != "sampled") {
    throw UsageError("--actions: expected greedy or sampled, got '" + a.actions + "'");
  }
  return ActionChoice{a.actions == "sampled", a.seed};
}

rl::SnnPolicyOptions policy_options(const ActionChoice& choice) {
  rl::SnnPolicyOptions opt;
  opt.greedy = !choice.sampled;
  opt.seed = choice.seed;
  return opt;
}

// --explain-stuck: each stuck case once more (the same episode: greedy actions are deterministic, sampled ones
// come from the case's own stream) with a policy that keeps its probabilities; for every stuck agent, what its
// last decision was and how much probability the three zero-speed actions held.
std::string explain_stuck(const std::vector<sim::TestCase>& cases, const std::vector<eval::CaseRecord>& records,
                          rl::SnnPolicy& policy, eval::Protocol protocol) {
  int agents = 0, stand = 0, turn = 0, move = 0;
  double p_still = 0;
  for (std::size_t c = 0; c < records.size(); ++c) {
    if (!records[c].any_stuck) continue;
    eval::Trajectory traj;
    eval::run_case(cases[c], policy, protocol, &traj);
    for (std::size_t i = 0; i < traj.goal_step.size(); ++i) {
      const std::vector<float>& p = policy.last_probabilities(static_cast<int>(i));
      if (traj.goal_step[i] >= 0 || traj.collision_step[i] >= 0 || p.empty()) continue;
      ++agents;
      const auto best = static_cast<std::size_t>(std::max_element(p.begin(), p.end()) - p.begin());
      const sim::DiscreteAction& a = sim::kActionTable.at(best);
      (a.speed_fraction > 0 ? move : (a.dheading_rad == 0 ? stand : turn)) += 1;
      for (std::size_t k = 0; k < p.size(); ++k) {
        if (sim::kActionTable.at(k).speed_fraction == 0) p_still += static_cast<double>(p[k]);
      }
    }
  }
  return fmt::format("    | stuck agents' last decision: {} agents; arg-max stand {}, turn in place {}, move {}; "
                     "mean p(speed 0) {}\n",
                     agents, stand, turn, move, agents > 0 ? fmt::format("{:.3f}", p_still / agents) : "n/a");
}



}  // namespace

// --policy: the scripted policies of the eval library, or ckpt:PATH (learned policy, fast path).
eval::PolicyFactory make_policy_factory(const std::string& spec, const ActionChoice& choice) {
  if (spec.rfind("ckpt:", 0) != 0) {
    if (choice.sampled) throw UsageError("--actions sampled needs a learned policy (ckpt:PATH), not '" + spec + "'");
    return eval::policy_factory(spec);
  }
  auto loaded = std::make_shared<rl::LoadedActor>(rl::load_actor(spec.substr(5)));
  spdlog::info("policy {}: {} actor from update {}, {} actions", spec, loaded->config.actor().encoder(),
               loaded->update, choice.sampled ? fmt::format("sampled (seed {})", choice.seed) : "greedy");
  const rl::SnnPolicyOptions opt = policy_options(choice);
  return [loaded, opt] { return rl::make_eval_policy(*loaded->actor, loaded->config, opt); };
}

std::string policy_file_label(const std::string& spec, const ActionChoice& choice) {
  if (spec.rfind("ckpt:", 0) != 0) return spec;
  const std::string label = "ckpt_" + fs::path(spec.substr(5)).stem().string();
  return choice.sampled ? fmt::format("{}_sampled_s{}", label, choice.seed) : label;
}

namespace {

std::string fmt3(double v) { return std::isnan(v) ? "  n/a" : fmt::format("{:.3f}", v); }

void run_eval(const EvalArgs& a) {
  const eval::Protocol protocol = eval::parse_protocol(a.protocol);
  const ActionChoice choice = parse_actions(a);
  const eval::PolicyFactory factory = make_policy_factory(a.policy, choice);
  std::unique_ptr<rl::SnnPolicy> explainer;
  if (a.explain_stuck) {
    if (a.policy.rfind("ckpt:", 0) != 0) {
      throw UsageError("--explain-stuck needs a learned policy (ckpt:PATH), not '" + a.policy + "'");
    }
    const rl::LoadedActor loaded = rl::load_actor(a.policy.substr(5));
    rl::SnnPolicyOptions opt = policy_options(choice);
    opt.record_probabilities = true;
    explainer = rl::make_eval_policy(*loaded.actor, loaded.config, opt);
  }
  const std::vector<int> ns = parse_int_list(a.agents, "--agents");
  const fs::path tc_dir = a.testcases.empty() ? shared_dir() / "data" / "testcases" : fs::path(a.testcases);
  // Check everything before running anything: every N has its set, and the output folders are writable.
  // Load every set first, so a missing or malformed one fails before any result is written.
  std::vector<std::vector<sim::TestCase>> sets;
  for (int n : ns) {
    if (n < 2) throw UsageError(fmt::format("--agents: N must be at least 2, got {}", n));
    const fs::path p = sim::test_case_path(tc_dir, n);
    if (!fs::exists(p)) throw InputError(fmt::format("no test cases for N = {}: {} does not exist", n, p.string()));
    sets.push_back(sim::load_test_cases(p));
    if (sets.back().front().agents.size() != static_cast<std::size_t>(n)) {
      throw InputError(fmt::format("{} holds cases of {} agents, expected {}", p.string(),
                                   sets.back().front().agents.size(), n));
    }
  }
  std::vector<int> svg_cases;
  if (!a.svg_dir.empty()) {
    svg_cases = parse_int_list(a.cases.empty() ? "0" : a.cases, "--cases");
  } else if (!a.cases.empty()) {
    throw UsageError("--cases needs --svg DIR");
  }
  ensure_writable_dir(a.out);
  if (!a.svg_dir.empty()) ensure_writable_dir(a.svg_dir);

  const std::string label = policy_file_label(a.policy, choice);
  const auto method = eval::paper_method_for_policy(a.policy);
  std::string table = fmt::format("policy {}{} | protocol {} | 500-case sets from {}\n", a.policy,
                                  choice.sampled ? fmt::format(" (sampled actions, seed {})", choice.seed) : "",
                                  to_string(protocol), tc_dir.string());
  table += "  N | %fail  = %coll  + %stuck | both | all-at-goal   | extra time p50 / p75 / p90 (s) | stuck agents: frozen\n";
  std::string summary =
      "n_agents,cases,pct_failures,pct_collisions,pct_stuck,both,all_at_goal,etg_p50,etg_p75,etg_p90,stuck_agents,"
      "frozen_agents\n";
  for (std::size_t si = 0; si < ns.size(); ++si) {
    const int n = ns[si];
    const auto& cases = sets[si];
    eval::EvalOptions opt;
    opt.protocol = protocol;
    opt.threads = a.threads;
    opt.progress_label = fmt::format("eval {} N={}", label, n);
    const auto records = eval::run_cases(cases, factory, opt);
    const fs::path csv = fs::path(a.out) / fmt::format("{}_agents_{:02d}.csv", label, n);
    eval::write_records_csv(csv, records);
    const eval::Table1Metrics m = eval::compute_table1(records);
    table += fmt::format("{:>3} | {:6.3f} = {:6.3f} + {:6.3f} | {:>4} | {:>3} ({:5.1f}%) | {} / {} / {}          | {} of {}\n",
                         n, m.pct_failures, m.pct_collisions, m.pct_stuck, m.both, m.successes,
                         100.0 * m.successes / std::max(1, m.cases), fmt3(m.etg_p50), fmt3(m.etg_p75),
                         fmt3(m.etg_p90), m.frozen_agents, m.stuck_agents);
    if (method) {
      if (const auto row = eval::paper_table1(*method, n)) {
        table += fmt::format("    | {:6.1f} = {:6.1f} + {:6.1f} |      |               | {:.2f} / {:.2f} / {:.2f}"
                             "   <- paper {}\n",
                             row->pct_failures, row->pct_collisions, row->pct_stuck, row->etg_p50, row->etg_p75,
                             row->etg_p90, *method);
      }
    }
    if (explainer) table += explain_stuck(cases, records, *explainer, protocol);
    summary += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}\n", n, m.cases, m.pct_failures, m.pct_collisions,
                           m.pct_stuck, m.both, m.successes, m.etg_p50, m.etg_p75, m.etg_p90, m.stuck_agents,
                           m.frozen_agents);
    for (int c : svg_cases) {
      if (c >= static_cast<int>(cases.size())) {
        throw UsageError(fmt::format("--cases: case {} does not exist for N = {} ({} cases)", c, n, cases.size()));
      }
      auto policy = factory();
      eval::Trajectory traj;
      const eval::CaseRecord rec = eval::run_case(cases[static_cast<std::size_t>(c)], *policy, protocol, &traj);
      eval::SvgOptions so;
      so.title = fmt::format("{}{} N={} case {}", a.policy, choice.sampled ? " (sampled)" : "", n, c);
      const fs::path svg = fs::path(a.svg_dir) / fmt::format("{}_agents_{:02d}_case_{:03d}.svg", label, n, c);
      write_file_atomic(svg, eval::render_case_svg(traj, rec, so));
      spdlog::info("wrote {}", svg.string());
    }
    spdlog::info("wrote {}", csv.string());
  }
  write_file_atomic(fs::path(a.out) / fmt::format("{}_{}_summary.csv", label, to_string(protocol)), summary);
  fmt::print("{}", table);
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* sub = app.add_subcommand("eval", "Evaluate a policy on the 500-case sets and print the Table I block");
  sub->add_option("--policy", args->policy, "orca | noncoop | static | ckpt:PATH")->capture_default_str();
  sub->add_option("--agents", args->agents, "Comma-separated agent counts")->capture_default_str();
  sub->add_option("--protocol", args->protocol, "table1 (10x time budget) | paper-casrl (5x)")->capture_default_str();
  sub->add_option("--out", args->out, "Folder for <policy>_agents_NN.csv")->capture_default_str();
  sub->add_option("--svg", args->svg_dir, "Also draw the cases of --cases as SVG into this folder");
  sub->add_option("--cases", args->cases, "Comma-separated case indices to draw (with --svg)");
  sub->add_option("--testcases", args->testcases, "Folder holding agents_NN.csv (default: shared/data/testcases)");
  sub->add_option("--threads", args->threads, "Worker threads (0: one per core)")->capture_default_str();
  sub->add_option("--actions", args->actions,
                  "greedy (arg-max, Table I) | sampled (draws from the policy's probabilities; a diagnostic)")
      ->capture_default_str();
  sub->add_option("--seed", args->seed, "Seed of the sampled actions (one stream per case)")->capture_default_str();
  sub->add_flag("--explain-stuck", args->explain_stuck,
                "For a learned policy: each stuck agent's last decision (arg-max kind, probability of speed 0)");
  sub->callback([args] { run_eval(*args); });
}

}  // namespace casrl::cli
