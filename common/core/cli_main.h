#pragma once
// The end of every casrl main(): parse, run, and turn errors into a logged message and an exit code
// (CLI11 parse errors: its own message, exit 2; casrl::Error subclasses: their code, see core/error.h).
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <exception>
#include <functional>

#include "core/error.h"
#include "core/memory.h"
#include "core/signals.h"

namespace casrl {

inline int run_cli(CLI::App& app, int argc, char** argv, const std::function<int()>& body) {
  ignore_sigpipe();  // a closed stdout pipe must never kill a casrl process (see core/signals.h)
  keep_freed_memory();
  // spdlog builds its registry (the default logger) on first use, inside Debian's uninstrumented libspdlog: made
  // here, before any thread exists, so that a DDS watchdog or stats thread logging first cannot race the main
  // thread's first log line (two ThreadSanitizer reports in the learner and the worker).
  spdlog::default_logger_raw();
  try {
    app.parse(argc, argv);
    return body();
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  } catch (const std::exception& e) {
    if (!forget_reported(std::current_exception())) spdlog::error("{}", e.what());  // else logged where it happened
    return exit_code_for(e);
  }
}

}  // namespace casrl
