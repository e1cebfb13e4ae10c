// core/isa_variant: when a portable executable hands itself to its x86-64-v4 copy.
#include <catch2/catch.hpp>

#include <string>

#include "core/error.h"
#include "core/isa_variant.h"

using casrl::choose_isa_variant;

TEST_CASE("a portable build switches to its AVX-512 copy only on an AVX-512 CPU with the copy present", "[core][isa]") {
  CHECK(choose_isa_variant("x86-64-v3", true, true, nullptr).exec);
  CHECK(choose_isa_variant("x86-64-v3", true, true, "x86-64-v4").exec);
  CHECK(choose_isa_variant("x86-64-v3", true, true, "").exec);
  const auto no_cpu = choose_isa_variant("x86-64-v3", false, true, nullptr);
  CHECK_FALSE(no_cpu.exec);
  CHECK(no_cpu.reason.find("no AVX-512") != std::string::npos);
  const auto no_copy = choose_isa_variant("x86-64-v3", true, false, nullptr);
  CHECK_FALSE(no_copy.exec);
  CHECK(no_copy.reason.find("no x86-64-v4 copy") != std::string::npos);
}

TEST_CASE("CASRL_ISA=x86-64-v3 keeps the portable code and other builds never switch", "[core][isa]") {
  CHECK_FALSE(choose_isa_variant("x86-64-v3", true, true, "x86-64-v3").exec);
  CHECK_FALSE(choose_isa_variant("x86-64-v4", true, true, nullptr).exec);  // the copy itself: no loop
  CHECK_FALSE(choose_isa_variant("native", true, true, nullptr).exec);
}

TEST_CASE("an unknown CASRL_ISA is refused naming it", "[core][isa]") {
  try {
    (void)choose_isa_variant("x86-64-v3", true, true, "avx512");
    FAIL("no error");
  } catch (const casrl::UsageError& e) {
    CHECK(std::string(e.what()).find("CASRL_ISA='avx512'") != std::string::npos);
  }
  // Refused whatever this build or CPU is: a typo must not silently pick one.
  CHECK_THROWS_AS(choose_isa_variant("x86-64-v4", false, false, "v3"), casrl::UsageError);
}

TEST_CASE("the copy is named after the executable with the instruction set appended", "[core][isa]") {
  CHECK(casrl::isa_variant_path("/opt/casrl/bin/casrl") == "/opt/casrl/bin/casrl.x86-64-v4");
  // The copy's process keeps the portable executable's name.
  CHECK(casrl::process_name_for("/opt/casrl/bin/casrl-learner.x86-64-v4") == "casrl-learner");
  CHECK(casrl::process_name_for("/opt/casrl/bin/casrl.x86-64-v4") == "casrl");
  CHECK(casrl::process_name_for("/opt/casrl/bin/casrl-learner") == "casrl-learner");
  CHECK(casrl::process_name_for(".x86-64-v4") == ".x86-64-v4");
  const std::string isa = casrl::build_isa();
  CHECK((isa == "x86-64-v3" || isa == "x86-64-v4" || isa == "native"));
}
