#include "core/error.h"

#include <mutex>

namespace casrl {

int exit_code_for(const std::exception& e) {
  if (dynamic_cast<const UsageError*>(&e) != nullptr) return kExitUsage;
  if (dynamic_cast<const InputError*>(&e) != nullptr) return kExitInput;
  if (dynamic_cast<const OutputError*>(&e) != nullptr) return kExitOutput;
  return kExitFailure;
}

namespace {

struct Reported {
  std::mutex mu;
  std::exception_ptr error;
  int exit_code = kExitFailure;
};

Reported& reported() {
  static Reported r;
  return r;
}

}  // namespace

void remember_reported(const std::exception_ptr& e, int exit_code) {
  Reported& r = reported();
  std::lock_guard<std::mutex> lock(r.mu);
  r.error = e;
  r.exit_code = exit_code;
}

bool is_reported(const std::exception_ptr& e) {
  Reported& r = reported();
  std::lock_guard<std::mutex> lock(r.mu);
  return e != nullptr && r.error == e;
}

int reported_exit_code() {
  Reported& r = reported();
  std::lock_guard<std::mutex> lock(r.mu);
  return r.error != nullptr ? r.exit_code : kExitFailure;
}

bool forget_reported(const std::exception_ptr& e) {
  Reported& r = reported();
  std::lock_guard<std::mutex> lock(r.mu);
  if (e == nullptr || r.error != e) return false;
  r.error = nullptr;
  r.exit_code = kExitFailure;
  return true;
}

}  // namespace casrl
