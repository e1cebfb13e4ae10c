#pragma once
// casrl's one exception type: a message a user can act on (what failed, where, why).
#include <exception>
#include <stdexcept>
#include <string>

namespace casrl {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Process exit codes used by every casrl command.
enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,  // the job ran but its check failed (e.g. a fixture above tolerance)
  kExitUsage = 2,    // bad command line, unknown policy, bad value
  kExitInput = 3,    // malformed or missing input file
  kExitOutput = 4,   // cannot write the result
};

// An Error that carries the exit code the CLI should return.
class UsageError : public Error {
 public:
  using Error::Error;
};
class InputError : public Error {
 public:
  using Error::Error;
};
class OutputError : public Error {
 public:
  using Error::Error;
};

// Maps an exception to its exit code (Error subclasses above, anything else kExitFailure).
int exit_code_for(const std::exception& e);

// An error logged where it happened, before run_cli (core/cli_main.h) catches it: a tool logs its error while its DDS
// entities still exist (report_errors_now, core/teardown_deadline.h), since a teardown that hangs ends the process
// before run_cli could log it. Remembered (one at a time) so that run_cli does not log it again and the teardown
// deadline exits with its code.
void remember_reported(const std::exception_ptr& e, int exit_code);
bool is_reported(const std::exception_ptr& e);
int reported_exit_code();                           // the remembered error's code; kExitFailure when there is none
bool forget_reported(const std::exception_ptr& e);  // true when e was the remembered error (now forgotten)

}  // namespace casrl
