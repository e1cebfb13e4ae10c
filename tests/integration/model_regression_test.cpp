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
  // docs/results.md (arm GL, update 9700): N=2 0.2 = 0.0 + 0.2 (499 at goal); N=4 4.0 = 0.4 + 3.6 (480 at goal).
  for (const Row r : {Row{2, 0, 1, 499}, Row{4, 2, 18, 480}}) {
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

TEST_CASE("models/casrl-cpu.ckpt has the networks of cpu-wide and the method of its last stage, cpu-wide-greedy",
          "[model][regression]") {
  const auto ck = casrl::config::read_checkpoint(fs::path(CASRL_SOURCE_DIR) / "models" / "casrl-cpu.ckpt");
  // cpu-wide to update 8800, cpu-wide-tune to 8900, then cpu-wide-greedy (each stage --init-from the one before):
  // a checkpoint stores the method of its last stage.
  const auto last = casrl::config::preset("cpu-wide-greedy");
  CHECK(ck.config().actor().SerializeAsString() == last.actor().SerializeAsString());
  CHECK(ck.config().critic().SerializeAsString() == last.critic().SerializeAsString());
  // The whole method too: only the run's length, threads, cadences and the preset's name may differ.
  auto method = ck.config();
  method.set_preset(last.preset());
  method.set_updates(last.updates());
  method.set_threads(last.threads());
  method.set_checkpoint_every(last.checkpoint_every());
  method.set_eval_episodes(last.eval_episodes());
  method.set_eval_every(last.eval_every());
  CHECK(casrl::config::method_difference(last, method).empty());
  CHECK(method.SerializeAsString() == last.SerializeAsString());
}
