// `casrl ckpt info FILE`: what a training checkpoint holds (config, widths, update, parameters, Adam, streams);
// `casrl ckpt average`: the mean weights of several checkpoints of a run.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "config/checkpoint.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/signals.h"
#include "core/teardown_deadline.h"
#include "rl/checkpoint_catalogue.h"
#include "transport/checkpoint_service.h"
#include "transport/dds.h"
#include "transport/secure_option.h"

namespace casrl::cli {

namespace {

struct PullArgs {
  std::int64_t version = -1;
  bool latest = false, best = false, force = false;
  std::string out;
  int domain = -1;
  double timeout_s = 30;
  transport::SecureOption secure;  // identity ckpt-client: may only request checkpoints
};

// `casrl ckpt list RUN_DIR` and `casrl ckpt pull` (the learner's catalogue, rl/checkpoint_catalogue.h).
void add_ckpt_catalogue_commands(CLI::App& ckpt) {
  auto dir = std::make_shared<std::string>();
  auto* list = ckpt.add_subcommand("list", "List a run folder's checkpoint catalogue (RUN_DIR/checkpoints/)");
  list->add_option("run_dir", *dir, "Run folder")->required();
  list->callback([dir] {
    std::printf("%s", rl::render_catalogue(rl::read_catalogue(*dir)).c_str());
    std::fflush(stdout);
  });
  auto a = std::make_shared<PullArgs>();
  auto* pull = ckpt.add_subcommand("pull", "Fetch a checkpoint from a running learner over DDS (chunked, verified)");
  auto* v = pull->add_option("--version", a->version, "That catalogued version");
  auto* l = pull->add_flag("--latest", a->latest, "The newest catalogued checkpoint (default)");
  auto* b = pull->add_flag("--best", a->best, "best.ckpt (highest fixed-evaluation goal rate)");
  v->excludes(l)->excludes(b);
  l->excludes(b);
  pull->add_option("--out", a->out, "File to write (atomically)")->required();
  pull->add_flag("--force", a->force, "Overwrite --out if it exists");
  pull->add_option("--domain", a->domain, "DDS domain (default $CASRL_DOMAIN, else 0)");
  pull->add_option("--timeout", a->timeout_s, "Seconds to wait for the learner")->capture_default_str();
  a->secure.add(*pull);
  pull->callback([a] {
    if (std::filesystem::exists(a->out) && !a->force) {
      throw UsageError(a->out + " exists; pass --force to overwrite it");
    }
    if (a->version < -1) throw UsageError("--version must be >= 0");
    const std::int64_t sel = a->best ? transport::kPullBest : a->version >= 0 ? a->version : transport::kPullLatest;
    a->secure.apply("ckpt-client");
    TeardownDeadline teardown("casrl ckpt pull");
    transport::Participant participant({transport::resolve_domain(a->domain)}, "casrl-ckpt-pull");
    TeardownArm arm_teardown(teardown);
    report_errors_now([&] {
      const transport::PulledCheckpoint got = transport::pull_checkpoint(participant, sel, a->timeout_s,
                                                                         &install_stop_handlers());
      write_file_atomic(a->out, got.bytes);
      std::printf("%s: version %lld (%s, %zu bytes, checksum verified)\n", a->out.c_str(),
                  static_cast<long long>(got.version), got.file_name.c_str(), got.bytes.size());
      std::fflush(stdout);
    });
  });
}

}  // namespace

void add_ckpt_command(CLI::App& app) {
  auto* ckpt = app.add_subcommand("ckpt", "Training checkpoints: inspect, average, list a run's catalogue, pull from a running learner");
  ckpt->require_subcommand(1);
  auto file = std::make_shared<std::string>();
  auto* info = ckpt->add_subcommand("info", "Print what a checkpoint holds (exit 3 if it is missing or damaged)");
  info->add_option("file", *file, "Checkpoint file (.ckp)")->required();
  info->callback([file] {
    // read_checkpoint throws InputError (exit 3) naming the file and what is wrong with it.
    const auto ck = config::read_checkpoint(*file);
    std::printf("%s\n%s", file->c_str(), config::describe(ck).c_str());
    std::fflush(stdout);
  });
  add_ckpt_catalogue_commands(*ckpt);

  struct AverageArgs {
    std::vector<std::string> files;
    std::string out;
    bool force = false;
  };
  auto av = std::make_shared<AverageArgs>();
  auto* average = ckpt->add_subcommand(
      "average", "Average the weights of checkpoints of one run (the newest one's state otherwise), for evaluation");
  average->add_option("files", av->files, "Checkpoint files (at least 2, same networks)")->required()->expected(2, -1);
  average->add_option("--out", av->out, "File to write (atomically)")->required();
  average->add_flag("--force", av->force, "Overwrite --out if it exists");
  average->callback([av] {
    if (std::filesystem::exists(av->out) && !av->force) {
      throw UsageError(av->out + " exists; pass --force to overwrite it");
    }
    std::vector<config::Checkpoint> cks;
    for (const auto& f : av->files) cks.push_back(config::read_checkpoint(f));
    const config::Checkpoint mean = config::average_weights(cks, av->files);
    config::write_checkpoint(av->out, mean);
    std::int64_t lo = cks[0].update(), hi = cks[0].update();
    for (const auto& c : cks) {
      lo = std::min<std::int64_t>(lo, c.update());
      hi = std::max<std::int64_t>(hi, c.update());
    }
    std::printf("%s: mean weights of %zu checkpoints (updates %lld-%lld); the rest is update %lld's\n",
                av->out.c_str(), cks.size(), static_cast<long long>(lo), static_cast<long long>(hi),
                static_cast<long long>(mean.update()));
    std::fflush(stdout);
  });
}

}  // namespace casrl::cli
