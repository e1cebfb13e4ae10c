#pragma once
// A bound on a service's teardown. Fast DDS 2.9 can deadlock on itself while entities are deleted (a receive
// thread and the event thread waiting on each other, eProsima/Fast-DDS#6502); the process would then never exit,
// and a fleet, a Slurm step or a test would wait on it forever. Declared as a service's first member and armed in
// its destructor's body, it lets the other members be destroyed and, if that has not finished in time, logs what
// happened and ends the process with kExitFailure (or the code given to arm(): a tool that has already reported
// its result keeps that result's code). Disarmed (its thread joined) when destroyed itself.
#include <condition_variable>
#include <exception>
#include <mutex>
#include <string>
#include <thread>
#include <utility>

#include "core/error.h"

namespace casrl {

class TeardownDeadline {
 public:
  static constexpr double kDefault_s = 30.0;

  explicit TeardownDeadline(std::string what) : what_(std::move(what)) {}
  ~TeardownDeadline();
  TeardownDeadline(const TeardownDeadline&) = delete;
  TeardownDeadline& operator=(const TeardownDeadline&) = delete;

  // Starts the clock (once; later calls do nothing). On expiry the process ends with `exit_code`.
  void arm(double seconds = kDefault_s, int exit_code = kExitFailure);

 private:
  std::string what_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false;
  std::thread watcher_;
};

// A tool's way of arming its deadline: declared after the tool's last DDS entity (so destroyed before the entities
// are), it arms the deadline on every way out of the scope. Left normally, the tool has printed its result, which
// keeps its code (kExitOk, stdout flushed first: std::_Exit flushes nothing); left by an exception, the code of the
// error report_errors_now logged, else kExitFailure.
//   TeardownDeadline teardown("casrl monitor");
//   transport::Participant participant(...);  ... readers, writers ...
//   TeardownArm arm_teardown(teardown);
//   return report_errors_now([&] { ... the tool's work ... });
class TeardownArm {
 public:
  explicit TeardownArm(TeardownDeadline& deadline, double seconds = TeardownDeadline::kDefault_s)
      : deadline_(deadline), seconds_(seconds), uncaught_(std::uncaught_exceptions()) {}
  ~TeardownArm();
  TeardownArm(const TeardownArm&) = delete;
  TeardownArm& operator=(const TeardownArm&) = delete;

 private:
  TeardownDeadline& deadline_;
  double seconds_;
  int uncaught_;
};

// Runs a tool's work inside the scope of its DDS entities. An error it throws is logged now, while they still exist:
// if their teardown then hangs, the deadline ends the process before run_cli could log it. The error is rethrown
// unchanged (its type and exit code stay; run_cli does not log it twice, core/error.h).
void log_current_error();
template <class Work>
decltype(auto) report_errors_now(Work&& work) {
  try {
    return std::forward<Work>(work)();
  } catch (...) {
    log_current_error();
    throw;
  }
}

}  // namespace casrl
