// `casrl demo`: a demo formation (circle of N agents, pair swaps; the paper's Fig. 5) run with a policy and drawn.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>

#include "commands.h"
#include "core/error.h"
#include "core/fs.h"
#include "eval/harness.h"
#include "eval/svg.h"
#include "sim/scenario.h"

namespace casrl::cli {

namespace {

struct DemoArgs {
  std::string formation = "circle";
  int agents = 16;
  std::string policy = "orca";
  std::string svg_dir = "demo_out";
  double radius_m = 0;  // circle radius; 0: grows with N so the agents fit
};

void run_demo(const DemoArgs& a) {
  if (a.agents < 2) throw UsageError(fmt::format("--agents must be at least 2, got {}", a.agents));
  std::vector<sim::AgentSpec> specs;
  if (a.formation == "circle") {
    const double r = a.radius_m > 0 ? a.radius_m : std::max(4.0, 0.35 * a.agents);
    specs = sim::demo_circle(a.agents, r);
  } else if (a.formation == "swap") {
    if (a.agents % 2 != 0) throw UsageError("--formation swap needs an even number of agents");
    specs = sim::demo_pair_swaps(a.agents / 2);
  } else {
    throw UsageError("unknown formation '" + a.formation + "' (expected circle or swap)");
  }
  const eval::PolicyFactory factory = make_policy_factory(a.policy);
  ensure_writable_dir(a.svg_dir);
  sim::TestCase tc{0, specs};
  auto policy = factory();
  eval::Trajectory traj;
  const eval::CaseRecord rec = eval::run_case(tc, *policy, eval::Protocol::kTable1, &traj);
  eval::SvgOptions so;
  so.title = fmt::format("{} {} agents, {}", a.formation, a.agents, a.policy);
  const auto path = std::filesystem::path(a.svg_dir) /
                    fmt::format("demo_{}_{}_{}.svg", a.formation, a.agents, policy_file_label(a.policy));
  write_file_atomic(path, eval::render_case_svg(traj, rec, so));
  fmt::print("{} with {} agents under {}: {} after {} steps ({:.1f} s); drawing {}\n", a.formation, a.agents,
             a.policy, rec.outcome(), rec.steps, rec.steps * 0.2, path.string());
}

}  // namespace

void add_demo_command(CLI::App& app) {
  auto args = std::make_shared<DemoArgs>();
  CLI::App* sub = app.add_subcommand("demo", "Run a demo formation (circle / pair swaps) and draw it as SVG");
  sub->add_option("--formation", args->formation, "circle | swap")->capture_default_str();
  sub->add_option("--agents", args->agents, "Number of agents (e.g. 6, 16, 50 as in the paper's Fig. 5)")
      ->capture_default_str();
  sub->add_option("--policy", args->policy, "orca | noncoop | static | ckpt:PATH")->capture_default_str();
  sub->add_option("--svg", args->svg_dir, "Output folder")->capture_default_str();
  sub->add_option("--radius", args->radius_m, "Circle radius in m (default grows with N)");
  sub->callback([args] { run_demo(*args); });
}

}  // namespace casrl::cli
