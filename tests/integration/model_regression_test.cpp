// The committed model must keep evaluating to the Table I numbers documented in docs/results.md: a change to the
// simulator, the observation, the actor or its fast path that moves them shows up here.
#include <catch2/catch.hpp>

#include <filesystem>

#include "eval/harness.h"
#include "rl/snn_policy.h"
#include "rl/trainer.h"

namespace fs = std::filesystem;
namespace ev = casrl::eval;

TEST_CASE("models/casrl-cpu.ckpt reproduces docs/results.md at N = 2 and 4", "[model][regression]") {
  const fs::path model = fs::path(CASRL_SOURCE_DIR) / "models" / "casrl-cpu.ckpt";
  REQUIRE(fs::exists(model));
  const auto loaded = std::make_shared<casrl::rl::LoadedActor>(casrl::rl::load_actor(model));
  ev::PolicyFactory factory = [loaded] { return casrl::rl::make_eval_policy(*loaded->actor, loaded->config); };
  struct Row {
    int n;
    int collisions, stuck, successes;
  };
  // docs/results.md (stage 2, update 27200): N=2 1.4 = 0.0 + 1.4 (493 at goal); N=4 5.4 = 0.0 + 5.4 (473 at goal).
  for (const Row r : {Row{2, 0, 7, 493}, Row{4, 0, 27, 473}}) {
    const auto cases = casrl::sim::load_test_cases(
        casrl::sim::test_case_path(fs::path(CASRL_SHARED_DIR) / "data" / "testcases", r.n));
    ev::EvalOptions opt;
    opt.show_progress = false;
    const ev::Table1Metrics m = ev::compute_table1(ev::run_cases(cases, factory, opt));
    INFO("N = " << r.n);
    CHECK(m.collisions == r.collisions);
    CHECK(m.stuck == r.stuck);
    CHECK(m.successes == r.successes);
  }
}
