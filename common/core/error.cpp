#include "core/error.h"

namespace casrl {

int exit_code_for(const std::exception& e) {
  if (dynamic_cast<const UsageError*>(&e) != nullptr) return kExitUsage;
  if (dynamic_cast<const InputError*>(&e) != nullptr) return kExitInput;
  if (dynamic_cast<const OutputError*>(&e) != nullptr) return kExitOutput;
  return kExitFailure;
}

}  // namespace casrl
