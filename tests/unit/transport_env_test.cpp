// The transport's environment variables: $CASRL_DOMAIN and $CASRL_HANDSHAKE_TIMEOUT_S are read, checked, and a
// bad value is a usage error naming the variable (never a silent fallback).
#include <catch2/catch.hpp>

#include <cstdlib>
#include <optional>
#include <string>

#include "core/error.h"
#include "transport/dds.h"

namespace transport = casrl::transport;

namespace {

// Sets one variable for the scope and restores what was there.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    if (value != nullptr) {
      ::setenv(name, value, 1);
    } else {
      ::unsetenv(name);
    }
  }
  ~ScopedEnv() {
    if (old_) {
      ::setenv(name_, old_->c_str(), 1);
    } else {
      ::unsetenv(name_);
    }
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

std::string usage_message(double (*f)()) {
  try {
    f();
  } catch (const casrl::UsageError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("the handshake watchdog bound is 5 s unless CASRL_HANDSHAKE_TIMEOUT_S says otherwise", "[transport]") {
  {
    ScopedEnv e("CASRL_HANDSHAKE_TIMEOUT_S", nullptr);
    CHECK(transport::default_handshake_timeout_s() == 5.0);
    CHECK(transport::DdsSecurity{}.handshake_timeout_s == 5.0);
  }
  {
    ScopedEnv e("CASRL_HANDSHAKE_TIMEOUT_S", "30");
    CHECK(transport::default_handshake_timeout_s() == 30.0);
    CHECK(transport::DdsSecurity{}.handshake_timeout_s == 30.0);
  }
  {
    ScopedEnv e("CASRL_HANDSHAKE_TIMEOUT_S", "");
    CHECK(transport::default_handshake_timeout_s() == 5.0);
  }
}

TEST_CASE("a malformed or out-of-range CASRL_HANDSHAKE_TIMEOUT_S is a usage error naming it", "[transport]") {
  for (const char* bad : {"abc", "5s", "0", "0.1", "601", "nan", "-3"}) {
    ScopedEnv e("CASRL_HANDSHAKE_TIMEOUT_S", bad);
    INFO(bad);
    const std::string msg = usage_message(&transport::default_handshake_timeout_s);
    CHECK(msg.find("CASRL_HANDSHAKE_TIMEOUT_S") != std::string::npos);
    CHECK(msg.find(bad) != std::string::npos);
  }
}

TEST_CASE("the DDS domain comes from the flag, then CASRL_DOMAIN, then 0, and is range-checked", "[transport]") {
  {
    ScopedEnv e("CASRL_DOMAIN", nullptr);
    CHECK(transport::resolve_domain(-1) == 0);
    CHECK(transport::resolve_domain(7) == 7);
  }
  {
    ScopedEnv e("CASRL_DOMAIN", "91");
    CHECK(transport::resolve_domain(-1) == 91);
    CHECK(transport::resolve_domain(3) == 3);
  }
  {
    ScopedEnv e("CASRL_DOMAIN", "x1");
    CHECK_THROWS_AS(transport::resolve_domain(-1), casrl::UsageError);
  }
  {
    ScopedEnv e("CASRL_DOMAIN", "233");
    CHECK_THROWS_AS(transport::resolve_domain(-1), casrl::UsageError);
  }
  CHECK_THROWS_AS(transport::resolve_domain(500), casrl::UsageError);
}
