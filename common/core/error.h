#pragma once
// casrl's one exception type: a message a user can act on (what failed, where, why).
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

}  // namespace casrl
