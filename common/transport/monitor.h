#pragma once
// A read-only view of a running fleet: the newest learner stats and every worker's newest heartbeat, with
// loss detection (silent longer than a timeout). Used by `casrl monitor`, `casrl fleet up`, `casrl scenario`
// and the integration tests; renders as a terminal table and as Prometheus text.
#include <casrl.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "transport/dds.h"

namespace casrl::transport {

struct WorkerView {
  wire::WorkerStatus status;
  double silent_s = 0;  // since the last heartbeat
  bool lost = false;
};

struct ServerView {
  wire::PolicyServerStats stats;
  double silent_s = 0;
  bool lost = false;
};

struct FleetSnapshot {
  std::optional<wire::LearnerStats> learner;
  double learner_silent_s = 0;
  bool learner_lost = false;
  std::map<std::uint32_t, WorkerView> workers;
  std::map<std::uint64_t, ServerView> servers;  // policy servers by session
};

class FleetObserver {
 public:
  explicit FleetObserver(Participant& p, double lost_after_s = 3.0);
  ~FleetObserver();
  FleetSnapshot snapshot() const;
  int matched_learners() const;

 private:
  using Clock = std::chrono::steady_clock;
  double lost_after_s_;
  mutable std::mutex mu_;
  std::optional<wire::LearnerStats> learner_;
  Clock::time_point learner_seen_;
  std::map<std::uint32_t, std::pair<wire::WorkerStatus, Clock::time_point>> workers_;
  std::unique_ptr<Reader<wire::LearnerStats>> stats_reader_;
  std::unique_ptr<Reader<wire::WorkerStatus>> status_reader_;
  std::map<std::uint64_t, std::pair<wire::PolicyServerStats, Clock::time_point>> servers_;
  std::unique_ptr<Reader<wire::PolicyServerStats>> server_reader_;
};

// Multi-line terminal view (no escape codes).
std::string render_text(const FleetSnapshot& s);
// Prometheus text exposition format (version 0.0.4) of describe_fleet (transport/fleet_metrics.h).
std::string render_prometheus(const FleetSnapshot& s);

}  // namespace casrl::transport

namespace casrl::transport {

// One settled view of a fleet (`casrl monitor --once`, `casrl fleet status`, `casrl health`): waits up to
// `learner_timeout_s` for the learner's stats, then up to `workers_timeout_s` more for the heartbeat of every
// worker the learner reports live, and returns the snapshot (the learner may still be missing).
FleetSnapshot settled_snapshot(const FleetObserver& observer, double learner_timeout_s, double workers_timeout_s,
                               const std::atomic<bool>* stop = nullptr);

}  // namespace casrl::transport
