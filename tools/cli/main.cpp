#include <spdlog/spdlog.h>

#include <cstdlib>
#include <exception>
#include <string_view>

#include "commands.h"
#include "core/cli_main.h"
#include "core/error.h"
#include "core/isa_variant.h"

namespace casrl::cli {

std::filesystem::path shared_dir() {
  if (const char* env = std::getenv("CASRL_SHARED"); env != nullptr && *env != '\0') return env;
  return CASRL_DEFAULT_SHARED_DIR;
}

}  // namespace casrl::cli

int main(int argc, char** argv) {
  // Training runs in the AVX-512 copy where the CPU has one; every other command stays portable, so evaluation
  // numbers do not depend on the CPU (core/isa_variant.h).
  if (argc > 1 && std::string_view(argv[1]) == "train") casrl::exec_isa_variant(argv);
  CLI::App app{"casrl: spiking-neural-network collision avoidance (simulator, evaluation, training, fleets)"};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Show help for every subcommand");
  casrl::cli::add_eval_command(app);
  casrl::cli::add_bench_command(app);
  casrl::cli::add_train_command(app);
  casrl::cli::add_bc_command(app);
  casrl::cli::add_demo_command(app);
  casrl::cli::add_nn_command(app);
  casrl::cli::add_ckpt_command(app);
  casrl::cli::add_plot_command(app);
  casrl::cli::add_energy_command(app);
  casrl::cli::add_fleet_command(app);
  casrl::cli::add_fleet_submit_commands(*app.get_subcommand("fleet"));
  casrl::cli::add_monitor_command(app);
  casrl::cli::add_scenario_command(app);
  casrl::cli::add_testcases_command(app);
  casrl::cli::add_chaos_command(app);
  casrl::cli::add_serve_command(app);
  casrl::cli::add_robots_command(app);
  casrl::cli::add_security_command(app);
  casrl::cli::add_health_command(app);
  casrl::cli::add_deploy_command(app);
  // Subcommands run in their parse callbacks.
  return casrl::run_cli(app, argc, argv, [] { return 0; });
}
