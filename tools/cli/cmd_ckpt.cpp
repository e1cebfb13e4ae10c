// `casrl ckpt info FILE`: what a training checkpoint holds (config, widths, update, parameters, Adam, streams).
#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "config/checkpoint.h"

namespace casrl::cli {

void add_ckpt_command(CLI::App& app) {
  auto* ckpt = app.add_subcommand("ckpt", "Training checkpoints: inspect");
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
}

}  // namespace casrl::cli
