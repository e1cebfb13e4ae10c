// In-process training: exact resume (3 + 2 updates == 5 in one go, bit for bit, single thread) and a short
// seeded run that clearly improves the goal rate on fixed evaluation episodes over the untrained policy.
#include <catch2/catch.hpp>
#include <unistd.h>

#include <filesystem>

#include "../support/checkpoint_match.h"
#include "config/checkpoint.h"
#include "config/config.h"
#include "core/error.h"
#include "rl/trainer.h"
#include "snn/net.h"

namespace fs = std::filesystem;
namespace rl = casrl::rl;
namespace cfgns = casrl::config;

namespace {

fs::path fresh(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("casrl_train_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

rl::TrainSummary train(const cfgns::TrainConfig& c, const fs::path& dir, std::int64_t updates, bool resume) {
  rl::TrainOptions o;
  o.run_dir = dir;
  o.updates = updates;
  o.resume = resume;
  o.progress = false;
  rl::Trainer t(c, o);
  return t.run();
}

// 3 updates, resume to 5, against 5 in one go: every tensor, the Adam state and the rollout state bit for bit.
void check_resume_exact(const cfgns::TrainConfig& c, const std::string& name) {
  const fs::path a = fresh(name + "_a"), b = fresh(name + "_b");
  train(c, a, 3, false);
  train(c, a, 5, true);
  train(c, b, 5, false);
  const cfgns::Checkpoint ca = cfgns::read_checkpoint(a / rl::Trainer::kCheckpointName);
  const cfgns::Checkpoint cb = cfgns::read_checkpoint(b / rl::Trainer::kCheckpointName);
  CHECK(ca.update() == 5);
  casrl::testing::check_same_training_state(ca, cb);
  fs::remove_all(a);
  fs::remove_all(b);
}

}  // namespace

TEST_CASE("resuming continues exactly for every actor encoder, both critics and two threads", "[train][resume]") {
  for (const std::string& enc : casrl::snn::actor_encoders()) {
    cfgns::TrainConfig c = cfgns::preset("tiny");
    c.set_threads(1);
    c.set_checkpoint_every(0);
    cfgns::apply_override(c, "actor.encoder=" + enc);
    INFO("encoder " << enc);
    check_resume_exact(c, enc);
  }
  cfgns::TrainConfig c = cfgns::preset("tiny");
  c.set_checkpoint_every(0);
  cfgns::apply_override(c, "critic.kind=lstm");
  c.set_threads(1);
  INFO("lstm critic");
  check_resume_exact(c, "lstm");
  c.set_threads(2);
  cfgns::apply_override(c, "critic.kind=gtr_mean");
  INFO("two threads");
  check_resume_exact(c, "threads2");
}

TEST_CASE("resuming from a checkpoint continues exactly", "[train][resume]") {
  cfgns::TrainConfig c = cfgns::preset("tiny");
  c.set_threads(1);
  c.set_checkpoint_every(0);
  const fs::path a = fresh("a"), b = fresh("b");
  train(c, a, 3, false);
  train(c, a, 5, true);
  train(c, b, 5, false);
  const cfgns::Checkpoint ca = cfgns::read_checkpoint(a / rl::Trainer::kCheckpointName);
  const cfgns::Checkpoint cb = cfgns::read_checkpoint(b / rl::Trainer::kCheckpointName);
  CHECK(ca.update() == 5);
  casrl::testing::check_same_training_state(ca, cb);
  CHECK(ca.stats().samples() == cb.stats().samples());
  // A run folder with a checkpoint is never overwritten without --resume.
  CHECK_THROWS_AS(train(c, b, 6, false), casrl::UsageError);
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST_CASE("a short seeded run clearly beats the untrained policy on fixed episodes", "[train][learning]") {
  cfgns::TrainConfig c = cfgns::preset("tiny");
  c.set_eval_episodes(60);
  c.set_eval_every(1000);  // only before and after
  const fs::path d = fresh("learn");
  const rl::TrainSummary s = train(c, d, 500, false);
  INFO("goal rate " << s.eval_goal_rate_first << " -> " << s.eval_goal_rate_last << ", reward "
                    << s.eval_reward_first << " -> " << s.eval_reward_last);
  // Untrained agents wander; trained ones should reach their goals in most fixed episodes.
  CHECK(s.eval_goal_rate_last >= s.eval_goal_rate_first + 0.3);
  CHECK(s.eval_reward_last > s.eval_reward_first);
  fs::remove_all(d);
}
