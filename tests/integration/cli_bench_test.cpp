// `casrl bench` end to end: `train` (two binaries alternately) and `dds` (the learner-side process, its weight peers
// and its trajectory peers over DDS on this machine), with bad options. Short runs: the benchmarks' machinery and
// accounting, not their numbers, are under test.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <filesystem>
#include <string>

#include "../support/cli.h"
#include "../support/fleet.h"

namespace {

namespace fs = std::filesystem;
using casrl::testing::run_cli;
const std::string& kCli = casrl::testing::cli_path();

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t pos = text.find(what); pos != std::string::npos; pos = text.find(what, pos + what.size())) ++n;
  return n;
}

// The delivered transitions/s that `bench dds` printed for k trajectory publishers; 0 when absent.
double delivered_per_s(const std::string& output, int k) {
  const std::string head = "trajectories: " + std::to_string(k) + " publisher process(es)";
  const auto line = output.find(head);
  if (line == std::string::npos) return 0;
  const auto rate = output.find(" s: ", line);  // "..., 1 s: 40215 transitions/s, ..."
  if (rate == std::string::npos || rate > output.find('\n', line)) return 0;
  return std::stod(output.substr(rate + 4));
}

const std::string kDomain = std::to_string(casrl::testing::domain_base() + 41);

}  // namespace

TEST_CASE("bench dds decodes every weight version in every peer and receives every paced trajectory",
          "[cli][bench][dds]") {
  // Paced well below loopback capacity, so every transition sent must arrive (flat out, the reader may drop). The
  // writers keep the last 32 batches (casrl_qos.xml): at 5,000 transitions/s that is ~0.8 s of a stalled reader
  // before one is lost. At 20,000/s (~0.2 s) a loaded CI machine lost 2.2 % once (batch p99 96 ms).
  const auto r = run_cli("bench dds --peers 2 --versions 3 --seconds 1 --workers 1,2 --rate 5000 --batch-kib 16 "
                         "--domain " + kDomain);
  INFO(r.output);
  REQUIRE(r.code == 0);
  CHECK(count(r.output, "weights broadcast: preset cpu (0.63 MiB), 2 peer processes, 3 versions") == 1);
  CHECK(count(r.output, "3 of 3 versions seen") == 1);
  CHECK(count(r.output, "trajectories: 1 publisher process(es), 16 KiB batches, paced 5000 transitions/s") == 1);
  CHECK(count(r.output, "trajectories: 2 publisher process(es), 16 KiB batches, paced 5000 transitions/s") == 1);
  CHECK(count(r.output, "received 100.0% of sent, 0 rejected") == 2);
  // The publishers send together: two paced at 5,000/s deliver ~10,000/s, not one's rate spread over a
  // staggered span (~5,000/s before the common start). Under ThreadSanitizer discovery may outlast the margin.
  if (casrl::testing::kSlowdown == 1) {
    CHECK(r.output.find("matched after the common start") == std::string::npos);
    CHECK(delivered_per_s(r.output, 2) > 1.5 * 5000);
  }
}

TEST_CASE("bench rejects a repetition, update or time count below its minimum, naming the option", "[cli][bench]") {
  // Each would otherwise run nothing (or take a median of nothing) and exit 0.
  for (const std::string bad : {"sim --reps 0", "sim --min-seconds 0", "train --fleet-reps 0", "fleet --updates 0"}) {
    const auto r = run_cli("bench " + bad);
    INFO(bad << ": " << r.output);
    CHECK(r.code == 2);
    const std::string option = bad.substr(bad.find("--"), bad.rfind(' ') - bad.find("--"));
    CHECK(r.output.find(option) != std::string::npos);
  }
}

TEST_CASE("bench dds rejects a bad preset or count with one message and a usage code", "[cli][bench][dds]") {
  // The preset is first needed inside the benchmark's DDS scope: its error is logged there, once.
  const auto preset = run_cli("bench dds --preset bogus --peers 1 --domain " + kDomain);
  INFO(preset.output);
  CHECK(preset.code == 2);
  CHECK(count(preset.output, "unknown preset 'bogus'") == 1);
  for (const std::string bad : {"--peers 0", "--versions 0", "--seconds 0", "--workers 1,0", "--rate -1",
                                "--batch-kib 0"}) {
    const auto r = run_cli("bench dds " + bad + " --domain " + kDomain);
    INFO(bad << ": " << r.output);
    CHECK(r.code == 2);
    CHECK(r.output.find(bad.substr(0, bad.find(' '))) != std::string::npos);
    CHECK(r.output.find("weights broadcast") == std::string::npos);
  }
}

TEST_CASE("bench train runs both binaries alternately and prints their samples per second ratio", "[cli][bench]") {
  const fs::path dir = fs::temp_directory_path() / ("casrl_cli_bench_train_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  // This build against itself: the comparison machinery, not a speed-up, is under test.
  const auto b = run_cli("bench train --baseline " + kCli + " --preset tiny --updates 6 --fleet-reps 2 --out " +
                       dir.string());
  INFO(b.output);
  REQUIRE(b.code == 0);
  for (const char* run_dir : {"base-0", "this-0", "base-1", "this-1"}) CHECK(fs::exists(dir / run_dir / "train_log.csv"));
  CHECK(b.output.find("run 1 baseline") != std::string::npos);
  CHECK(b.output.find("run 1 this") != std::string::npos);
  CHECK(b.output.find("ratio (this / baseline, samples/s): ") != std::string::npos);

  const auto neither = run_cli("bench train --preset tiny");
  CHECK(neither.code != 0);
  CHECK(neither.output.find("exactly one of --baseline or --commit") != std::string::npos);
  const auto missing = run_cli("bench train --baseline " + (dir / "no-such-casrl").string() + " --preset tiny");
  CHECK(missing.code != 0);
  CHECK(missing.output.find("does not exist") != std::string::npos);
  fs::remove_all(dir);
}
