// `casrl robots`: one process per robot + a world over ROS 2-style DDS topics, decisions from a policy server.
// The outcome and the drawing equal the in-process run of the same checkpoint bit for bit (the eval harness with
// the demo's SnnPolicy), and for circle4 / swap2x2 the file `casrl demo` draws.
#include <catch2/catch.hpp>

#include <cstdio>
#include <regex>

#include "../support/fleet.h"
#include "eval/harness.h"
#include "eval/svg.h"
#include "rl/snn_policy.h"
#include "rl/trainer.h"
#include "sim/scenario.h"
#include "sim/testcases.h"

namespace fs = std::filesystem;
using casrl::testing::slurp;

namespace {

const int kDomainBase = casrl::testing::domain_base();

int run(const std::string& args, const fs::path& out) {
  const int st = std::system(("CASRL_SHARED=" + std::string(CASRL_SHARED_DIR) + " " + casrl::testing::kCliExe + " " +
                              args + " >" + out.string() + " 2>&1")
                                 .c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

}  // namespace

TEST_CASE("robot processes over DDS reproduce the in-process run bit for bit", "[robots]") {
  const fs::path dir = fs::temp_directory_path() / ("casrl-robots-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string model = (fs::path(CASRL_SOURCE_DIR) / "models" / "casrl-cpu.ckpt").string();
  const std::string policy = "ckpt:" + model;
  int k = 0;
  for (const std::string scenario : {"circle4", "swap2x2", "random4"}) {
    CAPTURE(scenario);
    const fs::path out = dir / (scenario + ".out");
    const fs::path svg_dir = dir / scenario;
    const int code = run("robots --scenario " + scenario + " --policy " + policy + " --domain " +
                             std::to_string(kDomainBase + 40 + k++) + " --svg " + svg_dir.string() +
                             " --connect-timeout " + std::to_string(60 * casrl::testing::kSlowdown),
                         out);
    INFO(slurp(out));
    REQUIRE(code == 0);
    const std::string svg = slurp(svg_dir / ("robots_" + scenario + "_ckpt_casrl-cpu.svg"));
    REQUIRE(!svg.empty());

    // The same case in process: eval harness, greedy SnnPolicy with unlimited sensing (what demo / eval use).
    casrl::sim::TestCase tc;
    std::string title;
    if (scenario == "circle4") {
      tc = {0, casrl::sim::demo_circle(4, 4.0)};
      title = "circle 4 agents, " + policy;
    } else if (scenario == "swap2x2") {
      tc = {0, casrl::sim::demo_pair_swaps(2)};
      title = "swap 4 agents, " + policy;
    } else {
      tc = casrl::sim::load_test_cases(casrl::sim::test_case_path(fs::path(CASRL_SHARED_DIR) / "data" / "testcases", 4))
               .front();
      title = "random 4 agents (case 0), " + policy;
    }
    casrl::rl::LoadedActor loaded = casrl::rl::load_actor(model);
    casrl::rl::SnnPolicy p(std::move(loaded.actor), casrl::rl::SnnPolicyOptions{});
    casrl::eval::Trajectory traj;
    const casrl::eval::CaseRecord rec = casrl::eval::run_case(tc, p, casrl::eval::Protocol::kTable1, &traj);
    casrl::eval::SvgOptions so;
    so.title = title;
    REQUIRE(svg == casrl::eval::render_case_svg(traj, rec, so));
    REQUIRE(slurp(out).find(std::string(rec.outcome()) + " after " + std::to_string(rec.steps) + " steps") !=
            std::string::npos);

    if (scenario != "random4") {
      // ... and the very file `casrl demo` draws.
      const fs::path demo_dir = dir / ("demo-" + scenario);
      const std::string formation = scenario == "circle4" ? "circle" : "swap";
      REQUIRE(run("demo --formation " + formation + " --agents 4 --policy " + policy + " --svg " + demo_dir.string(),
                  dir / "demo.out") == 0);
      REQUIRE(slurp(demo_dir / ("demo_" + formation + "_4_ckpt_casrl-cpu.svg")) == svg);
    }
  }
  fs::remove_all(dir);
}
