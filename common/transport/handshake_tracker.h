#pragma once
// The handshake watchdog's bookkeeping, apart from Fast DDS (which only feeds it events): which expected peers
// have not yet completed a DDS-Security handshake with this participant, and which of them are overdue.
//
// A peer is pending from its discovery until the first of its endpoints arrives through (secure) endpoint
// discovery. Authentication alone is not enough: in Fast DDS 2.9 a handshake can finish on one side only, and that
// side then waits forever for endpoints the other side never sends. After this participant is re-created, every
// peer known before is pending again (`reseed`), so that one the new participant never even discovers is caught.
// Thread-safe: Fast DDS's listener threads report, the watchdog thread asks.
#include <chrono>
#include <cstddef>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace casrl::transport {

class HandshakeTracker {
 public:
  using Clock = std::chrono::steady_clock;
  // `expect`: participant-name prefixes this participant waits for (others are ignored).
  explicit HandshakeTracker(std::vector<std::string> expect);

  bool expects(const std::string& name) const;
  // Events, by remote GUID prefix.
  void discovered(const std::string& guid, const std::string& name, Clock::time_point now);
  void removed(const std::string& guid);        // left, lease expired, or refused by access control
  void authenticated(const std::string& guid);  // this side's handshake finished
  void endpoint_arrived(const std::string& guid);
  // This participant was re-created: every known peer must complete with the new one, from `now`.
  void reseed(Clock::time_point now);

  struct Overdue {
    std::string guid, name;
    double waited_s = 0;
    bool one_sided = false;  // authenticated here, but none of its endpoints arrived
  };
  // A pending peer older than `timeout_s` that was not reported yet (each is reported once per wait).
  std::optional<Overdue> next_overdue(Clock::time_point now, double timeout_s);
  std::size_t pending() const;

 private:
  struct Peer {
    std::string name;
    Clock::time_point since;
    bool authenticated = false;
    bool reseeded = false;  // known before a re-creation, not yet discovered again
    bool reported = false;
  };
  std::vector<std::string> expect_;
  mutable std::mutex mu_;
  std::map<std::string, Peer> pending_;
  std::map<std::string, std::string> known_;  // expected peers seen and not removed: GUID prefix -> name
};

}  // namespace casrl::transport
