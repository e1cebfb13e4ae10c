#include "transport/handshake_tracker.h"

#include <iterator>
#include <utility>

namespace casrl::transport {

HandshakeTracker::HandshakeTracker(std::vector<std::string> expect) : expect_(std::move(expect)) {}

bool HandshakeTracker::expects(const std::string& name) const {
  for (const auto& e : expect_) {
    if (name.rfind(e, 0) == 0) return true;
  }
  return false;
}

void HandshakeTracker::discovered(const std::string& guid, const std::string& name, Clock::time_point now) {
  if (!expects(name)) return;
  std::lock_guard<std::mutex> lock(mu_);
  // A peer known before our re-creation that appears under a new GUID re-created itself meanwhile: its old GUID
  // will never come back.
  for (auto it = pending_.begin(); it != pending_.end();) {
    const bool superseded = it->second.reseeded && it->second.name == name && it->first != guid;
    if (superseded) known_.erase(it->first);
    it = superseded ? pending_.erase(it) : std::next(it);
  }
  auto [it, fresh] = pending_.emplace(guid, Peer{name, now});
  if (!fresh) it->second.reseeded = false;
  known_.emplace(guid, name);
}

void HandshakeTracker::removed(const std::string& guid) {
  std::lock_guard<std::mutex> lock(mu_);
  pending_.erase(guid);
  known_.erase(guid);
}

void HandshakeTracker::authenticated(const std::string& guid) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = pending_.find(guid);
  if (it != pending_.end()) it->second.authenticated = true;
}

void HandshakeTracker::endpoint_arrived(const std::string& guid) {
  std::lock_guard<std::mutex> lock(mu_);
  pending_.erase(guid);
}

void HandshakeTracker::reseed(Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mu_);
  pending_.clear();
  for (const auto& [guid, name] : known_) {
    Peer p{name, now};
    p.reseeded = true;
    pending_.emplace(guid, std::move(p));
  }
}

std::optional<HandshakeTracker::Overdue> HandshakeTracker::next_overdue(Clock::time_point now, double timeout_s) {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& [guid, p] : pending_) {
    const double waited_s = std::chrono::duration<double>(now - p.since).count();
    if (waited_s < timeout_s || p.reported) continue;
    p.reported = true;
    return Overdue{guid, p.name, waited_s, p.authenticated};
  }
  return std::nullopt;
}

std::size_t HandshakeTracker::pending() const {
  std::lock_guard<std::mutex> lock(mu_);
  return pending_.size();
}

}  // namespace casrl::transport
