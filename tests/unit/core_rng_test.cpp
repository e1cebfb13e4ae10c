#include <catch2/catch.hpp>

#include "core/rng.h"

TEST_CASE("splitmix64 matches the published reference sequence", "[rng]") {
  // Reference values for seed 1234567 (Vigna's splitmix64.c).
  casrl::SplitMix64 r(1234567);
  CHECK(r.next() == 6457827717110365317ULL);
  CHECK(r.next() == 3203168211198807973ULL);
  CHECK(r.next() == 9817491932198370423ULL);
}

TEST_CASE("derived streams are reproducible and distinct", "[rng]") {
  auto a = casrl::make_stream(7, {1, 2});
  auto b = casrl::make_stream(7, {1, 2});
  auto c = casrl::make_stream(7, {1, 3});
  auto d = casrl::make_stream(8, {1, 2});
  const auto va = a.next();
  CHECK(va == b.next());
  CHECK(va != c.next());
  CHECK(va != d.next());
}

TEST_CASE("uniform draws stay in range", "[rng]") {
  casrl::SplitMix64 r(42);
  for (int i = 0; i < 10000; ++i) {
    const double u = r.uniform();
    REQUIRE(u >= 0.0);
    REQUIRE(u < 1.0);
    const auto k = r.uniform_int(2, 4);
    REQUIRE(k >= 2);
    REQUIRE(k <= 4);
  }
}

TEST_CASE("uniform_int hits every value of a small range", "[rng]") {
  casrl::SplitMix64 r(3);
  int seen[3] = {0, 0, 0};
  for (int i = 0; i < 3000; ++i) ++seen[r.uniform_int(0, 2)];
  for (int s : seen) CHECK(s > 800);
}
