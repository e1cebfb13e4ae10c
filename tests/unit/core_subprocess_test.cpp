// Owned child processes: output to the log file, exit status, signals, and no child outliving its owner.
#include <catch2/catch.hpp>
#include <unistd.h>
#include <signal.h>
#include <sys/wait.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "core/subprocess.h"

namespace fs = std::filesystem;

namespace {
fs::path tmp_log(const char* name) {
  const fs::path p = fs::temp_directory_path() / (std::string("casrl-sub-") + name + "-" + std::to_string(getpid()));
  fs::remove(p);
  return p;
}
std::string slurp(const fs::path& p) {
  std::stringstream ss;
  ss << std::ifstream(p).rdbuf();
  return ss.str();
}
}  // namespace

TEST_CASE("a child's stdout and stderr go to its log and its exit status is reported", "[subprocess]") {
  const fs::path log = tmp_log("out");
  casrl::Subprocess p({"/bin/sh", "-c", "echo out; echo err >&2; echo \"$CASRL_T\"; exit 3"}, log, {"CASRL_T=hello"});
  const auto st = p.wait(10);
  REQUIRE(st.has_value());
  REQUIRE(WEXITSTATUS(*st) == 3);
  REQUIRE(casrl::describe_status(*st) == "exit 3");
  REQUIRE_FALSE(casrl::exited_ok(*st));
  REQUIRE(slurp(log) == "out\nerr\nhello\n");
  fs::remove(log);
}

TEST_CASE("stop() ends a child that ignores nothing with SIGTERM, and one that ignores SIGTERM with SIGKILL",
          "[subprocess]") {
  const fs::path log = tmp_log("stop");
  casrl::Subprocess a({"/bin/sleep", "30"}, log);
  REQUIRE(a.running());
  REQUIRE(casrl::describe_status(a.stop(5)) == "killed by SIGTERM");
  casrl::Subprocess b({"/bin/sh", "-c", "trap '' TERM; echo ready; sleep 30"}, log);
  // Only once the trap is installed does SIGTERM stop working.
  for (int i = 0; i < 1000 && slurp(log).find("ready") == std::string::npos; ++i) ::usleep(10000);
  REQUIRE(slurp(log).find("ready") != std::string::npos);
  REQUIRE(casrl::describe_status(b.stop(0.5)) == "killed by SIGKILL");
  fs::remove(log);
}

TEST_CASE("the destructor kills a child still running", "[subprocess]") {
  const fs::path log = tmp_log("dtor");
  pid_t pid = 0;
  {
    casrl::Subprocess p({"/bin/sleep", "30"}, log);
    pid = p.pid();
    REQUIRE(::kill(pid, 0) == 0);
  }
  REQUIRE(::kill(pid, 0) == -1);  // reaped: no such process
  fs::remove(log);
}

TEST_CASE("a missing executable is an error naming it", "[subprocess]") {
  REQUIRE_THROWS_WITH(casrl::Subprocess({"/nonexistent/casrl-x"}, tmp_log("missing")),
                      Catch::Contains("/nonexistent/casrl-x"));
}
