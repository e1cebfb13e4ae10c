#pragma once
// The one option block of every casrl process: casrl-learner, casrl-worker, casrl-policy-server and the CLI
// commands that start or configure them (train, fleet up, fleet submit). add() registers the options a command
// takes under one help section ("Shared options"), with the same names, value names and texts everywhere, so help
// texts and validation cannot drift; a test compares that section across the executables
// (tests/integration/process_options_test.cpp). Command-specific defaults (e.g. the run folder's) go in the command's
// footer, not in these texts.
// Header-only: the transport library does not depend on CLI11, its command-line users do.
#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "config/config.h"
#include "transport/dds.h"
#include "transport/secure_option.h"

namespace casrl::transport {

// The help section every shared option is listed under.
inline constexpr const char* kSharedOptionsGroup = "Shared options";

struct ProcessOptions {
  enum Block : unsigned {
    kConfig = 1U << 0,   // --preset, --config, --set
    kDomain = 1U << 1,   // --domain
    kRunDir = 1U << 2,   // --run-dir
    kSecure = 1U << 3,   // --secure
    kMetrics = 1U << 4,  // --metrics
  };

  std::string preset = "cpu";
  std::string config_file;
  std::vector<std::string> overrides;
  int domain = -1;  // -1: $CASRL_DOMAIN, else 0 (resolve_domain)
  std::string run_dir;
  SecureOption secure;
  std::string metrics;  // "" off; "PORT" or "ADDR:PORT"

  // Registers the blocks in `which` on `app`, all in the shared help section.
  void add(CLI::App& app, unsigned which) {
    std::vector<CLI::Option*> added;
    if ((which & kConfig) != 0U) {
      added.push_back(app.add_option("--preset", preset, "Preset: " + config::preset_choices() +
                                                         " (default cpu); every process of a fleet must use the "
                                                         "same networks"));
      added.push_back(app.add_option("--config", config_file, "Protobuf text file applied on top of the preset"));
      added.push_back(app.add_option("--set", overrides,
                                     "Override a configuration key, e.g. --set ppo.epochs=4 (repeatable)"));
    }
    if ((which & kDomain) != 0U) {
      added.push_back(app.add_option("--domain", domain, "DDS domain (default $CASRL_DOMAIN, else 0)"));
    }
    if ((which & kRunDir) != 0U) {
      added.push_back(app.add_option("--run-dir", run_dir,
                                     "Run folder: config.txt, logs, checkpoint.ckpt, checkpoints/ (default: see below)"));
    }
    if ((which & kSecure) != 0U) added.push_back(secure.add(app));
    if ((which & kMetrics) != 0U) {
      added.push_back(app.add_option("--metrics", metrics,
                                     "Serve this process's numbers for Prometheus at http://[ADDR:]PORT/metrics "
                                     "(ADDR default 0.0.0.0)"));
    }
    for (CLI::Option* o : added) o->group(kSharedOptionsGroup);
  }

  // The configuration the options name (InputError/UsageError naming the problem).
  config::TrainConfig compose() const { return config::compose(preset, config_file, overrides); }
  int resolved_domain() const { return resolve_domain(domain); }

  // The same options as arguments for a child process (fleet up starts learner and workers with them).
  std::vector<std::string> config_args() const {
    std::vector<std::string> out = {"--preset", preset};
    if (!config_file.empty()) out.insert(out.end(), {"--config", config_file});
    for (const auto& o : overrides) out.insert(out.end(), {"--set", o});
    return out;
  }
};

}  // namespace casrl::transport
