// casrl-policy-server: serves a trained policy to robots over DDS (see policy_service.h).
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "config/config.h"
#include "core/cli_main.h"
#include "core/error.h"
#include "core/signals.h"
#include "policy_service.h"
#include "transport/dds.h"
#include "transport/process_options.h"

int main(int argc, char** argv) {
  CLI::App app{"casrl-policy-server: answers robots' action requests over DDS (service casrl/act)"};
  casrl::policy_server::ServerOptions opt;
  std::string checkpoint, pin;
  bool follow = false;
  double window_us = 200;
  app.add_option("--checkpoint", checkpoint, "Serve this checkpoint; reloaded when the file is replaced");
  app.add_flag("--follow", follow, "Serve the learner's newest weights (casrl/weights) as they arrive");
  app.add_option("--pin", pin, "Serve one version from --run-dir's catalogue: a version number, latest or best");
  casrl::transport::ProcessOptions common;
  using PO = casrl::transport::ProcessOptions;
  common.add(app, PO::kConfig | PO::kDomain | PO::kRunDir | PO::kSecure | PO::kMetrics);  // identity policy-server
  app.footer("--preset/--config/--set: with --follow, the learner's networks. --run-dir: the run folder whose "
             "checkpoints/ catalogue --pin reads (no default).");
  app.add_option("--batch-window-us", window_us, "How long a request waits for others to share its forward pass")
      ->capture_default_str();
  double quiet_us = opt.batch_quiet_s * 1e6;
  app.add_option("--batch-quiet-us", quiet_us,
                 "A batch closes early once no request arrived for this long (a lockstep burst is over); "
                 ">= the window: wait the whole window")
      ->capture_default_str();
  app.add_option("--max-batch", opt.max_batch, "Largest batch")->capture_default_str();
  app.add_option("--max-neighbours", opt.max_neighbours, "Neighbours observed (0: what the model was trained with)")
      ->capture_default_str();
  return casrl::run_cli(app, argc, argv, [&] {
    common.secure.apply("policy-server");  // serves casrl/act, reads weights (--follow)
    const int sources = (checkpoint.empty() ? 0 : 1) + (follow ? 1 : 0) + (pin.empty() ? 0 : 1);
    if (sources == 0) throw casrl::UsageError("give a policy source: --checkpoint FILE, --follow or --pin VERSION");
    if (!pin.empty() && sources > 1) throw casrl::UsageError("--pin cannot be combined with --checkpoint or --follow");
    if (!checkpoint.empty() && !follow) {
      opt.source = casrl::policy_server::Source::kCheckpoint;
    } else if (follow) {
      opt.source = casrl::policy_server::Source::kFollow;  // --checkpoint: served until the first weights arrive
      opt.follow = common.compose();
    } else {
      opt.source = casrl::policy_server::Source::kPin;
      if (common.run_dir.empty()) throw casrl::UsageError("--pin needs --run-dir DIR");
      opt.run_dir = common.run_dir;
      if (pin == "latest") {
        opt.pin_version = -1;
      } else if (pin == "best") {
        opt.pin_version = -2;
      } else {
        try {
          std::size_t end = 0;
          opt.pin_version = std::stoll(pin, &end);
          if (end != pin.size() || opt.pin_version < 0) throw std::invalid_argument(pin);
        } catch (const std::exception&) {
          throw casrl::UsageError("--pin '" + pin + "': expected a version number, latest or best");
        }
      }
    }
    opt.checkpoint = checkpoint;
    opt.batch_window_s = window_us * 1e-6;
    opt.batch_quiet_s = quiet_us * 1e-6;
    opt.domain = common.resolved_domain();
    opt.metrics = common.metrics;
    opt.stop = &casrl::install_stop_handlers();
    return casrl::policy_server::run_policy_server(opt);
  });
}
