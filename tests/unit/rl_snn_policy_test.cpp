// rl::SnnPolicy as an evaluation policy: greedy actions ignore the seed; sampled actions draw from one stream per
// case (keyed by the case's start), so a case's outcome depends on the seed and the case only, never on the thread
// that runs it or on the order of the cases.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <memory>

#include "eval/harness.h"
#include "rl/snn_policy.h"
#include "rl/trainer.h"
#include "sim/testcases.h"

namespace fs = std::filesystem;
namespace ev = casrl::eval;
namespace rl = casrl::rl;

namespace {

const fs::path kModel = fs::path(CASRL_SOURCE_DIR) / "models" / "casrl-cpu.ckpt";

std::vector<casrl::sim::TestCase> some_cases() {
  auto cases = casrl::sim::load_test_cases(
      casrl::sim::test_case_path(fs::path(CASRL_SHARED_DIR) / "data" / "testcases", 4));
  cases.resize(12);
  return cases;
}

ev::PolicyFactory factory(const std::shared_ptr<rl::LoadedActor>& loaded, bool greedy, std::uint64_t seed) {
  rl::SnnPolicyOptions opt;
  opt.greedy = greedy;
  opt.seed = seed;
  return [loaded, opt] { return rl::make_eval_policy(*loaded->actor, loaded->config, opt); };
}

std::vector<ev::CaseRecord> run(const std::vector<casrl::sim::TestCase>& cases, const ev::PolicyFactory& f,
                                int threads) {
  ev::EvalOptions opt;
  opt.threads = threads;
  opt.show_progress = false;
  auto out = ev::run_cases(cases, f, opt);
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.case_index < b.case_index; });
  return out;
}

bool same(const ev::CaseRecord& a, const ev::CaseRecord& b) {
  return a.case_index == b.case_index && a.steps == b.steps && a.collision == b.collision &&
         a.all_at_goal == b.all_at_goal && a.time_to_goal_s == b.time_to_goal_s;
}

int differing(const std::vector<ev::CaseRecord>& a, const std::vector<ev::CaseRecord>& b) {
  REQUIRE(a.size() == b.size());
  int n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) n += same(a[i], b[i]) ? 0 : 1;
  return n;
}

}  // namespace

TEST_CASE("sampled evaluation gives each case its own stream whatever the thread or the order", "[rl][policy]") {
  const auto loaded = std::make_shared<rl::LoadedActor>(rl::load_actor(kModel));
  const auto cases = some_cases();
  auto reversed = cases;
  std::reverse(reversed.begin(), reversed.end());

  const auto s1 = run(cases, factory(loaded, false, 1), 1);
  CHECK(differing(s1, run(cases, factory(loaded, false, 1), 2)) == 0);
  CHECK(differing(s1, run(reversed, factory(loaded, false, 1), 2)) == 0);
  // Another seed is another draw: most of the 12 episodes take other paths.
  CHECK(differing(s1, run(cases, factory(loaded, false, 2), 1)) >= 6);
  // Greedy actions are the arg-max: the seed changes nothing, and they are not the sampled ones.
  const auto g1 = run(cases, factory(loaded, true, 1), 1);
  CHECK(differing(g1, run(reversed, factory(loaded, true, 2), 2)) == 0);
  CHECK(differing(g1, s1) >= 6);
}

TEST_CASE("the start key tells cases apart and is the same for the same case", "[rl][policy]") {
  const auto cases = some_cases();
  casrl::sim::World a, b;
  a.reset(cases[0].agents);
  b.reset(cases[1].agents);
  const std::uint64_t k0 = rl::start_key(a);
  CHECK(k0 != rl::start_key(b));
  b.reset(cases[0].agents);
  CHECK(rl::start_key(b) == k0);
}
