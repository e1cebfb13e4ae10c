// casrl-learner: the PPO/STBP learner behind DDS (see learner_service.h).
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "config/config.h"
#include "core/cli_main.h"
#include "core/error.h"
#include "core/isa_variant.h"
#include "core/signals.h"
#include "learner_service.h"
#include "transport/dds.h"
#include "transport/process_options.h"

int main(int argc, char** argv) {
  casrl::exec_isa_variant(argv);  // the AVX-512 copy where the CPU has one (core/isa_variant.h)
  CLI::App app{"casrl-learner: PPO/STBP learner fed by rollout workers over DDS"};
  casrl::transport::ProcessOptions common;
  common.run_dir = "runs/fleet";
  using PO = casrl::transport::ProcessOptions;
  common.add(app, PO::kConfig | PO::kDomain | PO::kRunDir | PO::kSecure | PO::kMetrics);
  app.footer("--run-dir default: runs/fleet; it holds config.txt, learner_log.csv and checkpoint.ckpt, and a "
             "learner started on a run folder with a checkpoint resumes from it.");
  casrl::learner::LearnerOptions opt;
  app.add_option("--updates", opt.updates, "Stop at this update count (default: the configuration's)");
  app.add_option("--minutes", opt.minutes, "Also stop after this wall time");
  app.add_option("--max-policy-lag", opt.max_policy_lag, "Drop transitions older than this many versions")
      ->capture_default_str();
  app.add_option("--worker-timeout", opt.worker_timeout_s, "Seconds without a heartbeat before a worker is lost")
      ->capture_default_str();
  app.add_option("--queue", opt.queue_transitions, "Intake queue bound in transitions (default 4 x memory size)");
  app.add_option("--prefetch", opt.prefetch,
                 "Extra per-worker quotas collected while an update runs (0: on-policy like casrl train)")
      ->capture_default_str();
  app.add_option("--keep-every", opt.catalogue.every, "Catalogue every M-th checkpoint in RUN_DIR/checkpoints/")
      ->capture_default_str();
  app.add_option("--keep-last", opt.catalogue.keep_last, "Keep the last K catalogued checkpoints (plus best.ckpt)")
      ->capture_default_str();
  bool unlimited = false;
  app.add_flag("--no-flow-control", unlimited, "Let workers collect without limit (surplus is dropped)");
  bool quiet = false;
  app.add_option("--restarts", opt.restarts, "Times a supervisor restarted this process (set by casrl fleet up; "
                                            "reported to monitors)");
  app.add_flag("--no-progress", quiet, "No progress line");
  return casrl::run_cli(app, argc, argv, [&] {
    const casrl::config::TrainConfig cfg = common.compose();
    if (opt.max_policy_lag < 0) throw casrl::UsageError("--max-policy-lag must be >= 0");
    opt.run_dir = common.run_dir;
    opt.domain = common.resolved_domain();
    opt.metrics = common.metrics;
    common.secure.apply("learner");
    opt.progress = !quiet;
    opt.flow_control = !unlimited;
    if (opt.prefetch < 0 || opt.prefetch > 8) throw casrl::UsageError("--prefetch must be in [0, 8]");
    opt.stop = &casrl::install_stop_handlers();
    const auto s = casrl::learner::run_learner(cfg, opt);
    spdlog::info("learner stopped at update {} ({} samples consumed in {:.1f} s)", s.update, s.samples, s.wall_s);
    return 0;
  });
}
