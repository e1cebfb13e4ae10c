// `casrl train`: in-process PPO/STBP training with progress, telemetry, checkpoints and exact resume.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <ctime>

#include "commands.h"
#include "config/config.h"
#include "core/error.h"
#include "core/signals.h"
#include "rl/trainer.h"
#include "transport/process_options.h"

namespace casrl::cli {

namespace {

std::string default_run_dir(const std::string& preset) {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%d-%H%M%S", &tm);
  return "runs/" + preset + "-" + buf;
}

struct TrainArgs {
  transport::ProcessOptions common;  // --preset/--config/--set, --run-dir (default: runs/<preset>-<UTC time>, so a
                                     // second run never meets the first one's files)
  std::int64_t updates = -1;
  double minutes = 0;
  bool resume = false;
  std::string init_from;
  std::string select_on;
  rl::SelectionOptions select;  // its `every` default is the option's
};

void run_train(const TrainArgs& a) {
  const config::TrainConfig cfg = a.common.compose();
  rl::TrainOptions opt;
  opt.run_dir = a.common.run_dir.empty() ? default_run_dir(a.common.preset) : a.common.run_dir;
  opt.updates = a.updates;
  opt.minutes = a.minutes;
  opt.resume = a.resume;
  opt.init_from = a.init_from;
  opt.select = a.select;
  opt.select.val_dir = a.select_on;
  // Ctrl-C / SIGTERM / SIGHUP: finish the current update, write the checkpoint, exit cleanly.
  std::atomic<bool>& stop = install_stop_handlers();
  opt.stop = &stop;
  rl::Trainer trainer(cfg, opt);
  const rl::TrainSummary s = trainer.run();
  // A closed stdout (pipe reader gone, /dev/full) must not turn a finished training into an error.
  print_stdout(fmt::format("trained to update {} ({} samples) in {:.1f} s; checkpoint {}\n", s.updates, s.samples,
                           s.wall_s, s.checkpoint.string()));
  if (s.eval_goal_rate_first >= 0) {
    print_stdout(fmt::format("fixed evaluation episodes: goal rate {:.3f} -> {:.3f}, mean reward {:.3f} -> {:.3f}\n",
                             s.eval_goal_rate_first, s.eval_goal_rate_last, s.eval_reward_first,
                             s.eval_reward_last));
  }
  if (stop.load()) spdlog::info("stopped by signal; resume with --resume --run-dir {}", opt.run_dir.string());
}

}  // namespace

void add_train_command(CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* sub = app.add_subcommand("train", "Train the spiking policy in one process (PPO through the spikes)");
  args->common.add(*sub, transport::ProcessOptions::kConfig | transport::ProcessOptions::kRunDir);
  sub->footer("--run-dir default: runs/<preset>-<UTC time>; it holds config.txt, train_log.csv and checkpoint.ckpt.");
  sub->add_option("--updates", args->updates, "Stop after this many updates (default: the configuration's)");
  sub->add_option("--minutes", args->minutes, "Also stop after this wall time");
  auto* resume = sub->add_flag("--resume", args->resume, "Continue from RUN_DIR/checkpoint.ckpt");
  sub->add_option("--init-from", args->init_from,
                  "Start from another run's checkpoint (networks, Adam, update counter) with this configuration")
      ->excludes(resume)
      ->check(CLI::ExistingFile);
  sub->add_option("--select-on", args->select_on,
                  "Validation set (a casrl testcases folder, never the 500-case sets): every --select-every updates "
                  "score the policy on it (sum over N of %fail, table1) and keep the best as RUN_DIR/best.ckpt")
      ->check(CLI::ExistingDirectory);
  sub->add_option("--select-every", args->select.every, "Updates between validation scores")->capture_default_str();
  sub->callback([args] { run_train(*args); });
}

}  // namespace casrl::cli
