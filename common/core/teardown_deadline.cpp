#include "core/teardown_deadline.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "core/error.h"

namespace casrl {

void TeardownDeadline::arm(double seconds, int exit_code) {
  std::lock_guard<std::mutex> lock(mu_);
  if (watcher_.joinable()) return;
  watcher_ = std::thread([this, seconds, exit_code] {
    std::unique_lock<std::mutex> lk(mu_);
    if (cv_.wait_for(lk, std::chrono::duration<double>(seconds), [this] { return done_; })) return;
    spdlog::error("{}: shutdown did not finish within {:.0f} s (a DDS entity deletion blocked inside Fast DDS, "
                  "e.g. eProsima/Fast-DDS#6502); exiting without it",
                  what_, seconds);
    spdlog::default_logger()->flush();
    std::_Exit(exit_code);
  });
}

TeardownDeadline::~TeardownDeadline() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    done_ = true;
  }
  cv_.notify_all();
  if (watcher_.joinable()) watcher_.join();
}

TeardownArm::~TeardownArm() {
  if (std::uncaught_exceptions() > uncaught_) {
    deadline_.arm(seconds_, reported_exit_code());
    return;
  }
  std::fflush(stdout);
  deadline_.arm(seconds_, kExitOk);
}

void log_current_error() {
  const std::exception_ptr current = std::current_exception();
  if (current == nullptr || is_reported(current)) return;  // nested report_errors_now: logged once
  try {
    std::rethrow_exception(current);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    spdlog::default_logger()->flush();
    remember_reported(current, exit_code_for(e));
  } catch (...) {
    // not a std::exception: run_cli cannot print it either
  }
}

}  // namespace casrl
