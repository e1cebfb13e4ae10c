// The committed model must keep evaluating to the Table I numbers documented in docs/results.md: a change to the
// simulator, the observation, the actor or its fast path that moves them shows up here.
#include <catch2/catch.hpp>

#include <filesystem>

#include "config/checkpoint.h"
#include "config/config.h"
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
  // docs/results.md (arm WZ, update 8900): N=2 1.6 = 0.0 + 1.6 (492 at goal); N=4 4.4 = 0.2 + 4.2 (478 at goal).
  for (const Row r : {Row{2, 0, 8, 492}, Row{4, 1, 21, 478}}) {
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

TEST_CASE("models/casrl-cpu.ckpt has the networks of cpu-wide and the method of its last stage, cpu-wide-tune",
          "[model][regression]") {
  const auto ck = casrl::config::read_checkpoint(fs::path(CASRL_SOURCE_DIR) / "models" / "casrl-cpu.ckpt");
  // cpu-wide to update 8800, then cpu-wide-tune (--init-from): a checkpoint stores the method of its last stage.
  const auto tune = casrl::config::preset("cpu-wide-tune");
  CHECK(ck.config().actor().SerializeAsString() == tune.actor().SerializeAsString());
  CHECK(ck.config().critic().SerializeAsString() == tune.critic().SerializeAsString());
  // The whole method too: only the run's length, threads, cadences and the preset's name may differ.
  auto method = ck.config();
  method.set_preset(tune.preset());
  method.set_updates(tune.updates());
  method.set_threads(tune.threads());
  method.set_checkpoint_every(tune.checkpoint_every());
  method.set_eval_episodes(tune.eval_episodes());
  method.set_eval_every(tune.eval_every());
  CHECK(casrl::config::method_difference(tune, method).empty());
  CHECK(method.SerializeAsString() == tune.SerializeAsString());
}
