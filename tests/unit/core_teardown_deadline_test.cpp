// TeardownDeadline: a teardown that hangs ends the process with kExitFailure (or the code it was armed with) once
// the deadline passes; one that finishes disarms it (the process goes on and exits as it chooses). Each case runs in a forked child.
#include <catch2/catch.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <stdexcept>
#include <thread>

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
// normally or by an exception. Either way the deadline must end the process while the entity is destroyed.
[[noreturn]] void tool_scope_with_blocked_entity(bool throws) {
  struct BlockedEntity {
    ~BlockedEntity() { std::this_thread::sleep_for(std::chrono::seconds(60)); }
  };
  try {
    casrl::TeardownDeadline d("tool");
    BlockedEntity entity;
    casrl::TeardownArm arm(d, 0.2);
    if (throws) throw std::runtime_error("the tool's work failed");
  } catch (const std::runtime_error&) {
    ::_exit(9);  // not reached
  }
  ::_exit(8);  // not reached
}

}  // namespace

TEST_CASE("a tool's scope left normally or by an exception arms its deadline with the success or failure code",
          "[core]") {
  const bool throws = GENERATE(false, true);
  const ChildResult r = run_child([throws] { tool_scope_with_blocked_entity(throws); });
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
