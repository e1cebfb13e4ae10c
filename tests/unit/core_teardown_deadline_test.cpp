// TeardownDeadline: a teardown that hangs ends the process with kExitFailure (or the code it was armed with) once
// the deadline passes; one that finishes disarms it (the process goes on and exits as it chooses). A tool's error is
// logged before its entities go (report_errors_now), once. The deadline cases run in a forked child.
#include <catch2/catch.hpp>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "core/cli_main.h"
#include "core/error.h"
#include "core/teardown_deadline.h"

namespace {

using Clock = std::chrono::steady_clock;

struct ChildResult {
  int exit_code = -1;
  double took_s = 0;
};

template <class F>
ChildResult run_child(F body) {
  const auto t0 = Clock::now();
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    body();
    ::_exit(0);
  }
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  ChildResult r;
  r.took_s = std::chrono::duration<double>(Clock::now() - t0).count();
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

}  // namespace

TEST_CASE("a teardown that hangs past its deadline ends the process with the failure code", "[core]") {
  const ChildResult r = run_child([] {
    casrl::TeardownDeadline d("test");
    d.arm(0.3);
    std::this_thread::sleep_for(std::chrono::seconds(60));  // a destructor blocked forever
    ::_exit(0);
  });
  CHECK(r.exit_code == casrl::kExitFailure);
  CHECK(r.took_s >= 0.3);
  CHECK(r.took_s < 30);
}

TEST_CASE("a tool that has reported its result keeps that result's exit code when its teardown hangs", "[core]") {
  const ChildResult r = run_child([] {
    casrl::TeardownDeadline d("probe");
    d.arm(0.2, 3);
    std::this_thread::sleep_for(std::chrono::seconds(60));
    ::_exit(0);
  });
  CHECK(r.exit_code == 3);
  CHECK(r.took_s >= 0.2);
  CHECK(r.took_s < 30);
}

TEST_CASE("a teardown that finishes in time disarms its deadline", "[core]") {
  const ChildResult r = run_child([] {
    {
      casrl::TeardownDeadline d("test");
      d.arm(0.5);
      d.arm(0.01);  // a second arm changes nothing
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    std::this_thread::sleep_for(std::chrono::seconds(1));  // past the deadline: nothing may fire now
    ::_exit(7);
  });
  CHECK(r.exit_code == 7);
}

TEST_CASE("a deadline never armed does nothing", "[core]") {
  const ChildResult r = run_child([] {
    { casrl::TeardownDeadline d("test"); }
    ::_exit(5);
  });
  CHECK(r.exit_code == 5);
}

namespace {

// A tool's scope as the tools write it: the deadline, an entity whose destruction blocks, the arm after it; left
// normally, by an exception, or by an error its work reported (report_errors_now). Whichever way, the deadline must
// end the process while the entity is destroyed.
enum class Leave { kNormally, kByException, kByReportedError };

[[noreturn]] void tool_scope_with_blocked_entity(Leave how) {
  struct BlockedEntity {
    ~BlockedEntity() { std::this_thread::sleep_for(std::chrono::seconds(60)); }
  };
  try {
    casrl::TeardownDeadline d("tool");
    BlockedEntity entity;
    casrl::TeardownArm arm(d, 0.2);
    if (how == Leave::kByException) throw std::runtime_error("the tool's work failed");
    if (how == Leave::kByReportedError) {
      casrl::report_errors_now([] { throw casrl::InputError("checkpoint run/x.ckpt: bad checksum"); });
    }
  } catch (...) {
    ::_exit(9);  // not reached: the entity never finishes going
  }
  ::_exit(8);  // not reached
}

}  // namespace

TEST_CASE("a tool's scope left normally or by an exception arms its deadline with the success or failure code",
          "[core]") {
  const bool throws = GENERATE(false, true);
  const ChildResult r = run_child(
      [throws] { tool_scope_with_blocked_entity(throws ? Leave::kByException : Leave::kNormally); });
  CHECK(r.exit_code == (throws ? casrl::kExitFailure : casrl::kExitOk));
  CHECK(r.took_s >= 0.2);
  CHECK(r.took_s < 30);
}

TEST_CASE("a tool's teardown that finishes in time leaves the exit to the tool", "[core]") {
  const ChildResult r = run_child([] {
    {
      casrl::TeardownDeadline d("tool");
      casrl::TeardownArm arm(d, 0.2);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // past the deadline: nothing may fire now
    ::_exit(6);
  });
  CHECK(r.exit_code == 6);
}

namespace {

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("a tool's error is logged before its entities are destroyed, and a hung teardown exits with its code",
          "[core]") {
  const std::filesystem::path log = std::filesystem::temp_directory_path() /
                                    ("casrl-teardown-report-" + std::to_string(::getpid()) + ".log");
  std::filesystem::remove(log);
  const ChildResult r = run_child([&log] {
    spdlog::set_default_logger(spdlog::basic_logger_mt("child", log.string(), true));
    tool_scope_with_blocked_entity(Leave::kByReportedError);
  });
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  std::filesystem::remove(log);
  CHECK(r.exit_code == casrl::kExitInput);
  CHECK(count_of(text.str(), "checkpoint run/x.ckpt: bad checksum") == 1);
  CHECK(count_of(text.str(), "shutdown did not finish") == 1);
}

TEST_CASE("the command line logs an error once, whether or not the tool has logged it already", "[core]") {
  const bool reported_by_tool = GENERATE(false, true);
  std::ostringstream out;
  auto previous = spdlog::default_logger();
  spdlog::set_default_logger(
      std::make_shared<spdlog::logger>("capture", std::make_shared<spdlog::sinks::ostream_sink_mt>(out)));
  CLI::App app{"test"};
  app.add_subcommand("tool", "")->callback([reported_by_tool] {
    auto work = [] { throw casrl::InputError("malformed scenario file s.csv"); };
    if (reported_by_tool) {
      casrl::report_errors_now(work);
    } else {
      work();
    }
  });
  const char* argv[] = {"casrl", "tool"};
  const int code = casrl::run_cli(app, 2, const_cast<char**>(argv), [] { return 0; });
  spdlog::set_default_logger(previous);
  CHECK(code == casrl::kExitInput);
  CHECK(count_of(out.str(), "malformed scenario file s.csv") == 1);
  CHECK(casrl::reported_exit_code() == casrl::kExitFailure);  // forgotten once run_cli has it
}
