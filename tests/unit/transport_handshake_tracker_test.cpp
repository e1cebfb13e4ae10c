// The handshake watchdog's bookkeeping: which expected peers are overdue, and why (no Fast DDS involved).
#include <catch2/catch.hpp>

#include <chrono>

#include "transport/handshake_tracker.h"

using casrl::transport::HandshakeTracker;
using Clock = HandshakeTracker::Clock;
using std::chrono::milliseconds;

namespace {
const Clock::time_point t0 = Clock::now();
Clock::time_point at_s(double s) { return t0 + milliseconds(static_cast<long>(s * 1000)); }
}  // namespace

TEST_CASE("a peer is overdue until one of its endpoints arrives, and reported once", "[transport][watchdog]") {
  HandshakeTracker h({"casrl-learner"});
  h.discovered("L1", "casrl-learner", at_s(0));
  CHECK_FALSE(h.next_overdue(at_s(4.9), 5.0));
  const auto late = h.next_overdue(at_s(5.1), 5.0);
  REQUIRE(late);
  CHECK(late->guid == "L1");
  CHECK(late->name == "casrl-learner");
  CHECK(late->waited_s == Approx(5.1).margin(0.01));
  CHECK_FALSE(late->one_sided);
  CHECK_FALSE(h.next_overdue(at_s(20), 5.0));  // once per wait
  h.endpoint_arrived("L1");
  CHECK(h.pending() == 0);
}

TEST_CASE("authentication on this side alone does not end the wait", "[transport][watchdog]") {
  HandshakeTracker h({"casrl-learner"});
  h.discovered("L1", "casrl-learner", at_s(0));
  h.authenticated("L1");
  const auto late = h.next_overdue(at_s(6), 5.0);
  REQUIRE(late);
  CHECK(late->one_sided);

  HandshakeTracker done({"casrl-learner"});
  done.discovered("L1", "casrl-learner", at_s(0));
  done.authenticated("L1");
  done.endpoint_arrived("L1");
  CHECK_FALSE(done.next_overdue(at_s(60), 5.0));
}

TEST_CASE("peers it does not expect, removed and refused peers are never overdue", "[transport][watchdog]") {
  HandshakeTracker h({"casrl-worker-"});
  h.discovered("M", "casrl-monitor", at_s(0));
  h.discovered("W1", "casrl-worker-1", at_s(0));
  h.discovered("W2", "casrl-worker-2", at_s(0));
  CHECK(h.pending() == 2);
  h.removed("W1");
  h.removed("W2");
  CHECK_FALSE(h.next_overdue(at_s(60), 5.0));
  // A removed peer is not waited for again after a re-creation either.
  h.reseed(at_s(60));
  CHECK(h.pending() == 0);
}

TEST_CASE("after a re-creation every known peer is waited for again, even one never rediscovered",
          "[transport][watchdog]") {
  HandshakeTracker h({"casrl-learner", "casrl-worker-"});
  h.discovered("L1", "casrl-learner", at_s(0));
  h.discovered("W1", "casrl-worker-1", at_s(0));
  h.authenticated("L1");
  h.endpoint_arrived("L1");  // complete before the re-creation
  REQUIRE(h.next_overdue(at_s(5.5), 5.0)->guid == "W1");
  h.reseed(at_s(6));
  CHECK(h.pending() == 2);
  CHECK_FALSE(h.next_overdue(at_s(10.9), 5.0));  // the wait restarts at the re-creation
  h.discovered("L1", "casrl-learner", at_s(6.1));
  h.endpoint_arrived("L1");
  // W1 is never discovered by the new participant: overdue again, once.
  const auto late = h.next_overdue(at_s(11.1), 5.0);
  REQUIRE(late);
  CHECK(late->guid == "W1");
  CHECK_FALSE(h.next_overdue(at_s(30), 5.0));
}

TEST_CASE("a known peer that came back under a new GUID is not waited for under its old one",
          "[transport][watchdog]") {
  HandshakeTracker h({"casrl-worker-"});
  h.discovered("W2-old", "casrl-worker-2", at_s(0));
  h.endpoint_arrived("W2-old");
  h.reseed(at_s(1));
  h.discovered("W2-new", "casrl-worker-2", at_s(1.5));  // the worker re-created itself meanwhile
  h.endpoint_arrived("W2-new");
  CHECK(h.pending() == 0);
  CHECK_FALSE(h.next_overdue(at_s(30), 5.0));
  // And the old GUID is forgotten: a later re-creation waits only for the new one.
  h.reseed(at_s(31));
  const auto late = h.next_overdue(at_s(37), 5.0);
  REQUIRE(late);
  CHECK(late->guid == "W2-new");
  CHECK_FALSE(h.next_overdue(at_s(37), 5.0));
}
