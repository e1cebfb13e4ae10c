// `casrl train --select-on DIR`: validation scores logged, best.ckpt kept, the score reproduced by `casrl eval`,
// resume carrying the best over, and the refusals that keep a run folder's selection from being mixed up.
#include <catch2/catch.hpp>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "../support/cli.h"
#include "../support/csv_table.h"

namespace fs = std::filesystem;

namespace {

const fs::path kModel = fs::path(CASRL_SOURCE_DIR) / "models" / "casrl-cpu.ckpt";

using Result = casrl::testing::CliResult;
Result run(const std::string& args) { return casrl::testing::run_cli(args); }

using Row = std::map<std::string, std::string>;

std::vector<Row> read_csv(const fs::path& p) {
  const casrl::testing::CsvTable t(p.string());
  std::vector<Row> rows(t.size());
  for (std::size_t r = 0; r < t.size(); ++r) {
    for (const std::string& c : t.header()) rows[r][c] = t.cell(r, c);
  }
  return rows;
}

struct Dir {
  fs::path path;
  explicit Dir(const std::string& name) : path(fs::temp_directory_path() / (name + std::to_string(::getpid()))) {
    fs::remove_all(path);
  }
  ~Dir() { fs::remove_all(path); }
};

}  // namespace

TEST_CASE("train --select-on keeps the best validation checkpoint and eval reproduces its score", "[cli][train]") {
  Dir val("casrl_sel_val_"), val_b("casrl_sel_valb_"), run_dir("casrl_sel_run_");
  REQUIRE(run("testcases --agents 3,4 --cases 12 --seed 7 --out " + val.path.string()).code == 0);
  REQUIRE(run("testcases --agents 3,4 --cases 12 --seed 8 --out " + val_b.path.string()).code == 0);

  // From the committed model (a policy that succeeds and fails, so scores differ), one score per update.
  const Result model = run("ckpt info " + kModel.string());
  REQUIRE(model.code == 0);
  const std::size_t at = model.output.find("update ");
  REQUIRE(at != std::string::npos);
  const long start = std::stol(model.output.substr(model.output.find_first_not_of(' ', at + 7)));
  const std::string common = "--preset cpu-wide --run-dir " + run_dir.path.string() + " --set eval_episodes=0 ";
  const Result t = run("train " + common + "--init-from " + kModel.string() + " --updates " +
                       std::to_string(start + 3) + " --select-on " + val.path.string() + " --select-every 1");
  INFO(t.output);
  REQUIRE(t.code == 0);
  CHECK(t.output.find("validation at update") != std::string::npos);
  const auto rows = read_csv(run_dir.path / "selection.csv");
  REQUIRE(rows.size() >= 3);
  // The best flag marks each new minimum; the last flagged row is the overall minimum, and best.ckpt is its update.
  double best_sum = 1e9;
  std::string best_update;
  Row best_row;
  for (const Row& r : rows) {
    const double sum = std::stod(r.at("sum"));
    CHECK(std::stod(r.at("fail_03")) + std::stod(r.at("fail_04")) == Approx(sum).margin(2e-3));
    CHECK(r.at("best") == (sum < best_sum ? "1" : "0"));
    if (sum < best_sum) {
      best_sum = sum;
      best_update = r.at("update");
      best_row = r;
    }
  }
  REQUIRE(fs::exists(run_dir.path / "best.ckpt"));
  const Result info = run("ckpt info " + (run_dir.path / "best.ckpt").string());
  INFO(info.output);
  CHECK(info.output.find("update           " + best_update + " ") != std::string::npos);

  // The score is what `casrl eval --testcases` gives that checkpoint, to the printed digit.
  const Dir out("casrl_sel_eval_");
  const Result ev = run("eval --policy ckpt:" + (run_dir.path / "best.ckpt").string() + " --testcases " +
                        val.path.string() + " --agents 3,4 --threads 1 --out " + out.path.string());
  INFO(ev.output);
  REQUIRE(ev.code == 0);
  const auto summary = read_csv(out.path / "ckpt_best_table1_summary.csv");
  REQUIRE(summary.size() == 2);
  CHECK(std::stod(summary[0].at("pct_failures")) == Approx(std::stod(best_row.at("fail_03"))).margin(1e-3));
  CHECK(std::stod(summary[1].at("pct_failures")) == Approx(std::stod(best_row.at("fail_04"))).margin(1e-3));

  // Resumed, the run continues the log and remembers the best so far.
  const Result r = run("train " + common + "--resume --updates " + std::to_string(std::stoi(rows.back().at("update")) + 1) +
                       " --select-on " + val.path.string() + " --select-every 1");
  INFO(r.output);
  REQUIRE(r.code == 0);
  CHECK(r.output.find("best so far") != std::string::npos);
  const auto rows2 = read_csv(run_dir.path / "selection.csv");
  CHECK(rows2.size() == rows.size() + 1);
  CHECK(rows2.back().at("best") == (std::stod(rows2.back().at("sum")) < best_sum ? "1" : "0"));

  // Another validation set in the same folder: refused, naming the log; nothing is rewritten.
  const std::string before = [&] {
    std::stringstream ss;
    ss << std::ifstream(run_dir.path / "selection.csv").rdbuf();
    return ss.str();
  }();
  const Result other = run("train " + common + "--resume --updates " + std::to_string(start + 10) + " --select-on " +
                           val_b.path.string());
  CHECK(other.code != 0);
  CHECK(other.output.find("another validation set") != std::string::npos);
  std::stringstream after;
  after << std::ifstream(run_dir.path / "selection.csv").rdbuf();
  CHECK(after.str() == before);

  // No validation set there: a clear error before any training.
  const Dir empty("casrl_sel_empty_");
  fs::create_directories(empty.path);
  const Dir run2("casrl_sel_run2_");
  const Result none = run("train --preset tiny --updates 2 --run-dir " + run2.path.string() + " --select-on " +
                          empty.path.string());
  CHECK(none.code != 0);
  CHECK(none.output.find("holds no agents_NN.csv") != std::string::npos);
  CHECK_FALSE(fs::exists(run2.path / "checkpoint.ckpt"));

  // Stopped before its first score (only the log's header written), the run resumes and scores later.
  const Dir run3("casrl_sel_run3_");
  const std::string tiny = "train --preset tiny --run-dir " + run3.path.string() + " --select-on " + val.path.string() +
                           " --select-every 4 ";
  REQUIRE(run(tiny + "--updates 2").code == 0);
  CHECK(read_csv(run3.path / "selection.csv").empty());
  const Result later = run(tiny + "--updates 4 --resume");
  INFO(later.output);
  REQUIRE(later.code == 0);
  const auto rows3 = read_csv(run3.path / "selection.csv");
  REQUIRE(rows3.size() == 1);
  CHECK(rows3[0].at("update") == "4");
  CHECK(rows3[0].at("best") == "1");
  CHECK(fs::exists(run3.path / "best.ckpt"));
}
