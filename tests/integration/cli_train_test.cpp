// `casrl train`, `bc`, `ckpt info`, `ckpt average`, `plot` and `eval --policy ckpt:` end to end, with their errors and exit
// codes.
#include <catch2/catch.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "../support/checkpoint_match.h"
#include "../support/cli.h"
#include "config/checkpoint.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/isa_variant.h"

namespace fs = std::filesystem;

namespace {

const std::string& kCli = casrl::testing::cli_path();

using Result = casrl::testing::CliResult;
Result run(const std::string& args) { return casrl::testing::run_cli(args); }
using casrl::testing::run_command;

std::string slurp(const fs::path& p) {
  std::stringstream ss;
  ss << std::ifstream(p, std::ios::binary).rdbuf();
  return ss.str();
}

}  // namespace

TEST_CASE("train, inspect, plot and evaluate a checkpoint", "[cli][train]") {
  const fs::path dir = fs::temp_directory_path() / ("casrl_cli_train_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const Result t = run("train --preset tiny --updates 4 --run-dir " + dir.string());
  INFO(t.output);
  REQUIRE(t.code == 0);
  CHECK(t.output.find("actor {") != std::string::npos);  // the resolved configuration is printed
  REQUIRE(fs::exists(dir / "checkpoint.ckpt"));
  REQUIRE(fs::exists(dir / "config.txt"));
  REQUIRE(fs::exists(dir / "train_log.csv"));

  const Result info = run("ckpt info " + (dir / "checkpoint.ckpt").string());
  CHECK(info.code == 0);
  CHECK(info.output.find("update") != std::string::npos);

  const Result plot = run("plot " + dir.string());
  CHECK(plot.code == 0);
  CHECK(slurp(dir / "training_curves.svg").rfind("<svg", 0) == 0);

  const Result ev = run("eval --policy ckpt:" + (dir / "checkpoint.ckpt").string() + " --agents 2 --out " +
                        (dir / "eval").string());
  INFO(ev.output);
  CHECK(ev.code == 0);
  CHECK(ev.output.find("paper CASRL") != std::string::npos);
  CHECK(fs::exists(dir / "eval" / "ckpt_checkpoint_agents_02.csv"));

  // Training again into the same folder without --resume keeps the checkpoint.
  const std::string before = slurp(dir / "checkpoint.ckpt");
  CHECK(run("train --preset tiny --updates 4 --run-dir " + dir.string()).code == 2);
  CHECK(slurp(dir / "checkpoint.ckpt") == before);
  // --resume continues from it, with the stored method: a --set that would change it is named and ignored.
  const Result resumed = run("train --preset tiny --updates 6 --resume --run-dir " + dir.string() + " --set ppo.epochs=3");
  INFO(resumed.output);
  CHECK(resumed.code == 0);
  CHECK(resumed.output.find("differs and is ignored") != std::string::npos);
  CHECK(resumed.output.find("modified: ppo.epochs: 4 -> 3") != std::string::npos);
  // Resuming at or past the run's length trains nothing and says how to continue; the checkpoint stays.
  const std::string at6 = slurp(dir / "checkpoint.ckpt");
  const Result done = run("train --preset tiny --updates 5 --resume --run-dir " + dir.string());
  INFO(done.output);
  CHECK(done.code == 0);
  CHECK(done.output.find("nothing to train: the run is at update 6") != std::string::npos);
  CHECK(done.output.find("--updates above 6") != std::string::npos);
  CHECK(slurp(dir / "checkpoint.ckpt") == at6);

  // A corrupt checkpoint is refused with a message naming the file.
  std::string bytes = slurp(dir / "checkpoint.ckpt");
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x5a);
  std::ofstream(dir / "bad.ckpt", std::ios::binary) << bytes;
  const Result bad = run("ckpt info " + (dir / "bad.ckpt").string());
  CHECK(bad.code == 3);
  CHECK(bad.output.find("bad.ckpt") != std::string::npos);
  CHECK(run("eval --policy ckpt:" + (dir / "bad.ckpt").string() + " --agents 2 --out " + (dir / "e2").string()).code == 3);
  fs::remove_all(dir);
}

TEST_CASE("ckpt average writes the mean weights of a run's checkpoints, which evaluate, and keeps an existing file", "[cli][train]") {
  const fs::path dir = fs::temp_directory_path() / ("casrl_cli_average_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  REQUIRE(run("train --preset tiny --updates 2 --run-dir " + dir.string()).code == 0);
  fs::copy_file(dir / "checkpoint.ckpt", dir / "u2.ckpt");
  REQUIRE(run("train --preset tiny --updates 4 --resume --run-dir " + dir.string()).code == 0);
  const std::string u2 = (dir / "u2.ckpt").string(), u4 = (dir / "checkpoint.ckpt").string();
  const fs::path out = dir / "mean.ckpt";
  const Result a = run("ckpt average " + u2 + " " + u4 + " --out " + out.string());
  INFO(a.output);
  REQUIRE(a.code == 0);
  CHECK(a.output.find("mean weights of 2 checkpoints (updates 2-4); the rest is update 4's") != std::string::npos);
  const auto mean = casrl::config::read_checkpoint(out);
  const auto c2 = casrl::config::read_checkpoint(u2), c4 = casrl::config::read_checkpoint(u4);
  CHECK(mean.update() == 4);
  const auto v = casrl::config::blob_values(mean.actor(0), "mean"), v2 = casrl::config::blob_values(c2.actor(0), "u2"),
             v4 = casrl::config::blob_values(c4.actor(0), "u4");
  REQUIRE(v.size() == v2.size());
  for (std::size_t k = 0; k < v.size(); ++k) {
    REQUIRE(v[k] == static_cast<float>((static_cast<double>(v2[k]) + static_cast<double>(v4[k])) / 2.0));
  }
  const Result ev = run("eval --policy ckpt:" + out.string() + " --agents 2 --out " + (dir / "e").string());
  INFO(ev.output);
  CHECK(ev.code == 0);
  // An existing --out is kept unless --force; a damaged input is named (exit 3) and writes nothing.
  const std::string before = slurp(out);
  const Result again = run("ckpt average " + u2 + " " + u4 + " --out " + out.string());
  CHECK(again.code == 2);
  CHECK(again.output.find("exists; pass --force") != std::string::npos);
  CHECK(slurp(out) == before);
  std::string bytes = slurp(u2);
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x5a);
  std::ofstream(dir / "bad.ckpt", std::ios::binary) << bytes;
  const Result bad = run("ckpt average " + (dir / "bad.ckpt").string() + " " + u4 + " --out " + (dir / "m2.ckpt").string());
  CHECK(bad.code == 3);
  CHECK(bad.output.find("bad.ckpt") != std::string::npos);
  CHECK(!fs::exists(dir / "m2.ckpt"));
  CHECK(run("ckpt average " + u4 + " --out " + (dir / "m3.ckpt").string()).code == 2);  // one file is no average
  fs::remove_all(dir);
}

TEST_CASE("bc writes an update-0 checkpoint cloned from ORCA that train --init-from continues, and keeps an existing file", "[cli][train]") {
  const fs::path dir = fs::temp_directory_path() / ("casrl_cli_bc_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path out = dir / "bc.ckpt";
  const Result b = run("bc --preset tiny --samples 2000 --epochs 2 --out " + out.string());
  INFO(b.output);
  REQUIRE(b.code == 0);
  CHECK(b.output.find("behaviour-cloned from ORCA (2 epochs of") != std::string::npos);
  CHECK(b.output.find("held-out agreement") != std::string::npos);
  CHECK(b.output.find("epoch 2: cross-entropy") != std::string::npos);
  const auto ck = casrl::config::read_checkpoint(out);
  CHECK(ck.update() == 0);
  const Result t = run("train --preset tiny --updates 2 --init-from " + out.string() + " --run-dir " + (dir / "run").string());
  INFO(t.output);
  CHECK(t.code == 0);
  CHECK(fs::exists(dir / "run" / "checkpoint.ckpt"));
  const std::string before = slurp(out);
  const Result again = run("bc --preset tiny --samples 2000 --epochs 1 --out " + out.string());
  CHECK(again.code == 2);
  CHECK(again.output.find("exists; pass --force") != std::string::npos);
  CHECK(slurp(out) == before);
  CHECK(run("bc --preset tiny --samples 0 --out " + (dir / "x.ckpt").string()).code == 2);
  CHECK(!fs::exists(dir / "x.ckpt"));
  fs::remove_all(dir);
}

TEST_CASE("a run folder in use by another process is refused by train and the learner, and nothing in it changes", "[cli][train]") {
  const fs::path dir = fs::temp_directory_path() / ("casrl_cli_train_lock_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  REQUIRE(run("train --preset tiny --updates 2 --run-dir " + dir.string()).code == 0);
  const std::string ckpt = slurp(dir / "checkpoint.ckpt"), log = slurp(dir / "train_log.csv");
  // A partial checkpoint write of the holder: the refused process must not remove it as a leftover.
  const fs::path partial = dir / ".checkpoint.ckpt.tmp123456";
  std::ofstream(partial) << "half";
  const std::string pid = std::to_string(::getpid());
  {
    const casrl::RunFolderLock held(dir);  // this process plays the running trainer
    const Result t = run("train --preset tiny --resume --updates 4 --run-dir " + dir.string());
    INFO(t.output);
    CHECK(t.code == casrl::kExitUsage);
    CHECK(t.output.find("run folder " + dir.string() + " is in use by another casrl process (pid " + pid + ")") !=
          std::string::npos);
    // (--minutes: a learner that wrongly started would wait for workers; this bounds the test instead)
    const Result l = run_command(std::string(CASRL_BINARY_DIR) + "/learner/casrl-learner --preset tiny --updates 4 "
                                 "--minutes 0.1 --domain 231 --run-dir " + dir.string());
    INFO(l.output);
    CHECK(l.code == casrl::kExitUsage);
    CHECK(l.output.find("is in use by another casrl process (pid " + pid + ")") != std::string::npos);
    CHECK(slurp(dir / "checkpoint.ckpt") == ckpt);
    CHECK(slurp(dir / "train_log.csv") == log);
    CHECK(fs::exists(partial));
  }
  // Released (as the kernel releases it when its holder dies): the run resumes.
  const Result t = run("train --preset tiny --resume --updates 4 --run-dir " + dir.string());
  INFO(t.output);
  CHECK(t.code == 0);
  CHECK(t.output.find("resumed from") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("bad training configuration is rejected naming the key", "[cli][train]") {
  const Result r = run("train --preset tiny --set ppo.epoch=3 --run-dir /tmp/casrl_never_created");
  CHECK(r.code == 2);
  CHECK(r.output.find("ppo.epoch") != std::string::npos);
  const Result g = run("train --preset tiny --set ppo.gamma=1.5 --run-dir /tmp/casrl_never_created");
  CHECK(g.code == 2);
  CHECK(g.output.find("ppo.gamma") != std::string::npos);
  CHECK_FALSE(fs::exists("/tmp/casrl_never_created"));
  CHECK(run("train --preset gpu").code == 2);
}

TEST_CASE("training runs the AVX-512 copy on CPUs that have it and resumes exactly there", "[cli][train][isa]") {
  const std::string copy = casrl::isa_variant_path(kCli);
  const bool cpu_v4 = casrl::cpu_has_x86_64_v4();
#if CASRL_EXPECT_ISA_V4
  REQUIRE(fs::exists(copy));  // this tree builds the copies (CASRL_ISA_VARIANTS, on an AVX-512 machine)
#endif
  const bool switches = cpu_v4 && fs::exists(copy);
  const fs::path dir = fs::temp_directory_path() / ("casrl_cli_isa_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  // Two threads: the case a buffer's alignment once made irreproducible in AVX-512 code (snn_neuron_test).
  const std::string args = " --preset tiny --set threads=2";
  const Result a3 = run("train" + args + " --updates 3 --run-dir " + (dir / "a").string());
  INFO(a3.output);
  REQUIRE(a3.code == 0);
  CHECK((a3.output.find("running the x86-64-v4 copy") != std::string::npos) == switches);
  const Result a5 = run("train" + args + " --updates 5 --resume --run-dir " + (dir / "a").string());
  INFO(a5.output);
  REQUIRE(a5.code == 0);
  const Result b5 = run("train" + args + " --updates 5 --run-dir " + (dir / "b").string());
  INFO(b5.output);
  REQUIRE(b5.code == 0);
  const casrl::config::Checkpoint ca = casrl::config::read_checkpoint(dir / "a" / "checkpoint.ckpt");
  const casrl::config::Checkpoint cb = casrl::config::read_checkpoint(dir / "b" / "checkpoint.ckpt");
  CHECK(ca.update() == 5);
  casrl::testing::check_same_training_state(ca, cb);

  // The copy's process keeps the name `casrl` (what ps, pgrep -x and the fleet scripts look for).
  const Result comm = run_command("(" + kCli + " train" + args + " --updates 100000 --minutes 0.1 --run-dir " +
                                  (dir / "e").string() + " >/dev/null 2>&1 & p=$!; sleep 2; echo \"comm=$(cat /proc/$p/comm)\"; " +
                                  "wait $p)");
  INFO(comm.output);
  CHECK(comm.output.find("comm=casrl\n") != std::string::npos);

  // CASRL_ISA=x86-64-v3 keeps the portable code; a value casrl does not know is refused before anything runs.
  const Result v3 = run_command("CASRL_ISA=x86-64-v3 " + kCli + " train" + args + " --updates 1 --run-dir " +
                                (dir / "c").string());
  INFO(v3.output);
  CHECK(v3.code == 0);
  CHECK(v3.output.find("x86-64-v4 copy") == std::string::npos);
  const Result bad = run_command("CASRL_ISA=avx512 " + kCli + " train" + args + " --updates 1 --run-dir " +
                                 (dir / "d").string());
  CHECK(bad.code == 2);
  CHECK(bad.output.find("CASRL_ISA='avx512'") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "d"));
  // Other commands never switch: evaluation numbers do not depend on the CPU.
  const Result ev = run("eval --policy orca --agents 2 --out " + (dir / "eval").string());
  CHECK(ev.code == 0);
  CHECK(ev.output.find("x86-64-v4 copy") == std::string::npos);
  fs::remove_all(dir);
}
