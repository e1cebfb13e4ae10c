// `casrl eval` end to end: result files, SVG drawing, and clear errors with exit codes on bad input.
#include <catch2/catch.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include "../support/cli.h"

namespace fs = std::filesystem;

namespace {

const std::string& kCli = casrl::testing::cli_path();
const fs::path kShared = CASRL_SHARED_DIR;

using Result = casrl::testing::CliResult;
Result run(const std::string& args) { return casrl::testing::run_cli(args); }

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("casrl_cli_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::size_t count_lines(const fs::path& p) {
  std::ifstream in(p);
  std::size_t n = 0;
  std::string line;
  while (std::getline(in, line)) ++n;
  return n;
}

// DIR/agents_02.csv with the cases of the shared N = 2 set named in `keep`, renumbered from 0 in file order.
void write_n2_cases(const fs::path& dir, const std::set<std::string>& keep) {
  fs::create_directories(dir);
  std::ifstream in(kShared / "data/testcases/agents_02.csv");
  std::ofstream o(dir / "agents_02.csv");
  std::string line;
  std::getline(in, line);
  o << line << "\n";
  std::map<std::string, int> renumber;
  while (std::getline(in, line)) {
    const std::string c = line.substr(0, line.find(','));
    if (keep.count(c) == 0) continue;
    const int k = renumber.emplace(c, static_cast<int>(renumber.size())).first->second;
    o << k << line.substr(line.find(',')) << "\n";
  }
}

}  // namespace

TEST_CASE("eval writes one row per case and draws the requested cases", "[cli][eval]") {
  const fs::path out = fresh_dir("ok");
  const Result r = run("eval --policy orca --agents 2,4 --out " + out.string() + " --svg " + (out / "svg").string() +
                       " --cases 0,17");
  INFO(r.output);
  REQUIRE(r.code == 0);
  for (const char* f : {"orca_agents_02.csv", "orca_agents_04.csv"}) {
    REQUIRE(fs::exists(out / f));
    CHECK(count_lines(out / f) == 501);
  }
  std::ifstream in(out / "orca_agents_04.csv");
  std::string header;
  std::getline(in, header);
  CHECK(header ==
        "case,steps,collision,all_at_goal,any_stuck,outcome,stuck_agents,frozen_agents,time_to_goal_0,time_to_goal_1,"
        "time_to_goal_2,"
        "time_to_goal_3,extra_time_to_goal_0,extra_time_to_goal_1,extra_time_to_goal_2,extra_time_to_goal_3");
  CHECK(r.output.find("paper ORCA") != std::string::npos);
  CHECK(r.output.find(" 2 |  4.400 =  4.400 +  0.000") != std::string::npos);
  const fs::path svg = out / "svg" / "orca_agents_04_case_017.svg";
  REQUIRE(fs::exists(svg));
  std::stringstream ss;
  ss << std::ifstream(svg).rdbuf();
  CHECK(ss.str().rfind("<svg", 0) == 0);
  CHECK(ss.str().find("polyline") != std::string::npos);
  fs::remove_all(out);
}

TEST_CASE("unknown policy is a usage error naming the accepted values", "[cli][eval]") {
  const fs::path out = fresh_dir("pol");
  const Result r = run("eval --policy rvo3 --agents 2 --out " + out.string());
  CHECK(r.code == 2);
  CHECK(r.output.find("unknown policy 'rvo3'") != std::string::npos);
  CHECK(fs::is_empty(out));
  fs::remove_all(out);
}

TEST_CASE("an N without a test file fails before anything is written", "[cli][eval]") {
  const fs::path out = fresh_dir("n7");
  const Result r = run("eval --policy noncoop --agents 2,7 --out " + out.string());
  CHECK(r.code == 3);
  CHECK(r.output.find("no test cases for N = 7") != std::string::npos);
  CHECK(fs::is_empty(out));
  fs::remove_all(out);
}

TEST_CASE("a malformed test-case file names file and line, and keeps existing results", "[cli][eval]") {
  const fs::path out = fresh_dir("bad");
  const fs::path tc = out / "tc";
  fs::create_directories(tc);
  fs::copy_file(kShared / "data/testcases/agents_02.csv", tc / "agents_02.csv");
  std::ofstream(tc / "agents_03.csv") << "case,agent,start_x,start_y,goal_x,goal_y,pref_speed,radius\n"
                                      << "0,0,1,2,3,4,1.0,0.5\n0,1,1,2,x,4,1.0,0.5\n";
  std::ofstream(out / "orca_agents_02.csv") << "previous results\n";
  const Result r = run("eval --policy orca --agents 2,3 --testcases " + tc.string() + " --out " + out.string());
  CHECK(r.code == 3);
  CHECK(r.output.find("agents_03.csv:3:") != std::string::npos);
  CHECK(r.output.find("goal_x") != std::string::npos);
  std::ifstream keep(out / "orca_agents_02.csv");
  std::string line;
  std::getline(keep, line);
  CHECK(line == "previous results");
  fs::remove_all(out);
}

TEST_CASE("an output path that is not a writable folder is an output error", "[cli][eval]") {
  const fs::path out = fresh_dir("file");
  std::ofstream(out / "plain") << "x";
  const Result r = run("eval --policy orca --agents 2 --out " + (out / "plain").string());
  CHECK(r.code == 4);
  CHECK(r.output.find("output folder") != std::string::npos);
  fs::remove_all(out);
}

TEST_CASE("sampled actions of a checkpoint are labelled apart from greedy ones and need a learned policy",
          "[cli][eval]") {
  const fs::path out = fresh_dir("sampled");
  const fs::path tc = out / "tc";
  // The first 20 cases of the N = 2 set: enough to run, quick to evaluate.
  std::set<std::string> first20;
  for (int c = 0; c < 20; ++c) first20.insert(std::to_string(c));
  write_n2_cases(tc, first20);
  const std::string model = std::string(CASRL_SOURCE_DIR) + "/models/casrl-cpu.ckpt";
  const std::string base = "eval --policy ckpt:" + model + " --agents 2 --threads 1 --testcases " + tc.string() +
                           " --out " + out.string();
  const Result g = run(base);
  INFO(g.output);
  REQUIRE(g.code == 0);
  const Result s = run(base + " --actions sampled --seed 7");
  INFO(s.output);
  REQUIRE(s.code == 0);
  CHECK(s.output.find("(sampled actions, seed 7)") != std::string::npos);
  CHECK(fs::exists(out / "ckpt_casrl-cpu_agents_02.csv"));
  CHECK(fs::exists(out / "ckpt_casrl-cpu_sampled_s7_agents_02.csv"));
  CHECK(fs::exists(out / "ckpt_casrl-cpu_sampled_s7_table1_summary.csv"));
  CHECK(count_lines(out / "ckpt_casrl-cpu_sampled_s7_agents_02.csv") == 21);
  // The same seed gives the same file, byte for byte.
  std::stringstream first, again;
  first << std::ifstream(out / "ckpt_casrl-cpu_sampled_s7_agents_02.csv").rdbuf();
  REQUIRE(run(base + " --actions sampled --seed 7").code == 0);
  again << std::ifstream(out / "ckpt_casrl-cpu_sampled_s7_agents_02.csv").rdbuf();
  CHECK(first.str() == again.str());

  const Result orca = run("eval --policy orca --agents 2 --actions sampled --out " + out.string());
  CHECK(orca.code == 2);
  CHECK(orca.output.find("--actions sampled needs a learned policy") != std::string::npos);
  const Result bad = run(base + " --actions softmax");
  CHECK(bad.code == 2);
  CHECK(bad.output.find("--actions: expected greedy or sampled, got 'softmax'") != std::string::npos);
  fs::remove_all(out);
}

TEST_CASE("explain-stuck accounts for every stuck agent of the table with its last decision", "[cli][eval]") {
  const fs::path out = fresh_dir("explain");
  const fs::path tc = out / "tc";
  // The one case of the N = 2 set where the committed model (arm GL, update 9700) gets stuck, 76 (frozen), and three
  // where it does not.
  write_n2_cases(tc, {"0", "1", "76", "172"});
  const std::string model = std::string(CASRL_SOURCE_DIR) + "/models/casrl-cpu.ckpt";
  const Result r = run("eval --policy ckpt:" + model + " --agents 2 --threads 1 --explain-stuck --testcases " +
                       tc.string() + " --out " + out.string());
  INFO(r.output);
  REQUIRE(r.code == 0);
  // "  2 | ... | F of K" and "    | stuck agents' last decision: K agents; arg-max stand S, turn in place T, move M; ..."
  std::smatch row, why;
  REQUIRE(std::regex_search(r.output, row, std::regex(R"(\n  2 \|.*\| (\d+) of (\d+)\n)")));
  REQUIRE(std::regex_search(r.output, why, std::regex(R"(last decision: (\d+) agents; arg-max stand (\d+), turn in place (\d+), move (\d+); mean p\(speed 0\) ([0-9.]+))")));
  const int stuck = std::stoi(row[2]);
  CHECK(stuck > 0);
  CHECK(std::stoi(why[1]) == stuck);
  CHECK(std::stoi(why[2]) + std::stoi(why[3]) + std::stoi(why[4]) == stuck);
  const double p0 = std::stod(why[5]);
  CHECK((p0 >= 0.0 && p0 <= 1.0));

  const Result orca = run("eval --policy orca --agents 2 --explain-stuck --out " + out.string());
  CHECK(orca.code == 2);
  CHECK(orca.output.find("--explain-stuck needs a learned policy") != std::string::npos);
  fs::remove_all(out);
}

TEST_CASE("bad protocol and bad agent lists are usage errors", "[cli][eval]") {
  CHECK(run("eval --protocol fast --agents 2 --out /tmp").code == 2);
  CHECK(run("eval --agents 2,x --out /tmp").code == 2);
  CHECK(run("eval --agents 1 --out /tmp").code == 2);
}

TEST_CASE("demo draws a formation and rejects unknown ones", "[cli][demo]") {
  const fs::path out = fresh_dir("demo");
  const Result r = run("demo --formation swap --agents 4 --policy orca --svg " + out.string());
  INFO(r.output);
  REQUIRE(r.code == 0);
  CHECK(fs::exists(out / "demo_swap_4_orca.svg"));
  CHECK(run("demo --formation spiral --svg " + out.string()).code == 2);
  CHECK(run("demo --formation swap --agents 5 --svg " + out.string()).code == 2);
  fs::remove_all(out);
}
