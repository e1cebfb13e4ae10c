// `casrl bc`: a warm start by behaviour cloning from ORCA (rl/behaviour_cloning.h), written as an update-0
// checkpoint for `casrl train --init-from`. An option of issue 10, reported apart from the from-scratch recipe.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <memory>
#include <string>

#include "commands.h"
#include "config/checkpoint.h"
#include "config/config.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/progress.h"
#include "core/signals.h"
#include "rl/behaviour_cloning.h"
#include "rl/session.h"
#include "transport/process_options.h"

namespace casrl::cli {

namespace {

struct BcArgs {
  transport::ProcessOptions common;  // --preset/--config/--set
  std::string out;
  bool force = false;
  std::int64_t samples = 200000;
  double held_out = 0.1;
  int max_agents = 0;
  rl::BcOptions bc;
};

void run_bc(const BcArgs& a) {
  const config::TrainConfig cfg = a.common.compose();
  if (std::filesystem::exists(a.out) && !a.force) throw UsageError(a.out + " exists; pass --force to overwrite it");
  if (!(a.held_out > 0 && a.held_out < 1)) throw UsageError("--held-out must be in (0, 1)");
  const int max_agents = a.max_agents > 0 ? a.max_agents : config::max_agents_at(cfg, 1);
  const auto t0 = std::chrono::steady_clock::now();
  std::atomic<bool>& stop = install_stop_handlers();
  spdlog::info("collecting {} ORCA decisions in training scenarios of up to {} agents", a.samples, max_agents);
  const rl::Demonstrations train = rl::collect_orca_demonstrations(cfg, max_agents, a.samples, cfg.seed(),
                                                                     rl::DemoSplit::kTrain);
  const auto held_n = std::max<std::int64_t>(1, static_cast<std::int64_t>(static_cast<double>(a.samples) * a.held_out));
  const rl::Demonstrations held = rl::collect_orca_demonstrations(cfg, max_agents, held_n, cfg.seed(),
                                                                    rl::DemoSplit::kHeldOut);
  spdlog::info("{} training decisions from {} episodes, {} held out", train.labels.size(), train.episodes,
               held.labels.size());
  rl::LearnerSession s = rl::LearnerSession::fresh(cfg);
  const auto [agree0, mse0] = rl::bc_scores(s.core->actor(), s.core->critic(), held);
  spdlog::info("before: held-out agreement with ORCA {:.3f}, value MSE {:.4f}", agree0, mse0);
  rl::BcOptions opt = a.bc;
  opt.stop = &stop;
  Progress progress("bc", static_cast<std::int64_t>(train.labels.size()) * opt.epochs, "samples");
  opt.progress = &progress;
  SplitMix64 rng = rl::bc_shuffle_stream(cfg.seed());
  const auto epochs = rl::behaviour_clone(s.core->actor(), s.core->critic(), train, held, opt, rng,
                                          [](const rl::BcEpochStats& e) {
                                            spdlog::info("epoch {}: cross-entropy {:.4f}, value MSE {:.4f} | held out: "
                                                         "agreement {:.3f}, value MSE {:.4f}",
                                                         e.epoch, e.train_loss, e.value_mse, e.held_out_agreement,
                                                         e.held_out_value_mse);
                                          });
  progress.finish();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  config::write_checkpoint(a.out, s.checkpoint(wall_s));
  const auto [agree1, mse1] = rl::bc_scores(s.core->actor(), s.core->critic(), held);
  print_stdout(fmt::format("{}: behaviour-cloned from ORCA ({} epochs of {} decisions, {:.1f} s); held-out agreement "
                           "{:.3f} -> {:.3f}, value MSE {:.4f} -> {:.4f}; train with --init-from {}\n",
                           a.out, epochs.size(), train.labels.size(), wall_s, agree0, agree1, mse0, mse1, a.out));
  if (stop.load()) spdlog::info("stopped by signal after {} full epochs; the checkpoint holds what was trained", epochs.size());
}

}  // namespace

void add_bc_command(CLI::App& app) {
  auto args = std::make_shared<BcArgs>();
  CLI::App* sub = app.add_subcommand(
      "bc", "Warm start: behaviour-clone the actor (and fit the critic) from ORCA, for train --init-from");
  args->common.add(*sub, transport::ProcessOptions::kConfig);
  sub->add_option("--out", args->out, "Checkpoint to write (update 0)")->required();
  sub->add_flag("--force", args->force, "Overwrite --out if it exists");
  sub->add_option("--samples", args->samples, "ORCA decisions to learn from")->capture_default_str();
  sub->add_option("--held-out", args->held_out, "Extra share of decisions for scoring")->capture_default_str();
  sub->add_option("--max-agents", args->max_agents, "Scenario size (default: the curriculum's first stage)");
  sub->add_option("--epochs", args->bc.epochs, "Passes over the decisions")->capture_default_str();
  sub->add_option("--minibatch", args->bc.minibatch, "Decisions per step")->capture_default_str();
  sub->add_option("--lr", args->bc.lr, "Adam learning rate")->capture_default_str();
  sub->callback([args] { run_bc(*args); });
}

}  // namespace casrl::cli
