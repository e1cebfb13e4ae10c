#pragma once
// casrl-policy-server: answers action requests from robots over DDS (service "casrl/act" in the ROS 2 pattern,
// common/transport/rpc.h). Requests that arrive within `batch_window_s` of the first waiting one (or fill
// `max_batch`) are answered by one batched forward of the actor (casrl::policy::Policy, the same code a robot
// program embeds). The policy comes from a checkpoint file (reloaded when the file is replaced), from the
// learner's weights topic (--follow) or from one version of a run folder's catalogue (--pin); a new version is
// swapped in between batches only. Bad requests get an error reply naming the problem and are counted by kind;
// stats go to "casrl/policy_server_stats" about once a second.
#include <casrl.h>

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "config/casrl.pb.h"
#include "core/teardown_deadline.h"

namespace casrl::policy_server {

enum class Source { kCheckpoint, kFollow, kPin };

struct ServerOptions {
  int domain = 0;
  Source source = Source::kCheckpoint;
  std::filesystem::path checkpoint;            // kCheckpoint (also the starting policy for kFollow when given)
  std::optional<config::TrainConfig> follow;   // kFollow: the learner's configuration (its networks)
  std::filesystem::path run_dir;               // kPin
  std::int64_t pin_version = -1;               // kPin: >= 0 a version, -1 latest, -2 best
  double batch_window_s = 200e-6;              // how long the first request of a batch waits for company
  double batch_quiet_s = 50e-6;                // ... but the batch closes once no request came for this long
  int max_batch = 256;
  int max_neighbours = 0;                      // 0: what the model was trained with
  double reload_poll_s = 0.25;                 // --checkpoint: how often the file is checked for replacement
  double stats_period_s = 1.0;
  std::string metrics;                         // --metrics [ADDR:]PORT: Prometheus endpoint ("" off)
  std::atomic<bool>* stop = nullptr;
};

// Counters a test or a benchmark can read from an in-process server.
struct ServerCounters {
  std::uint64_t requests = 0, replies = 0, batches = 0, swaps = 0;
  std::int64_t version = -1;
  std::uint64_t by_status[8] = {};
};

class PolicyServer {
 public:
  // Loads the first policy (checkpoint, pin) or starts following; throws InputError/UsageError when it cannot.
  explicit PolicyServer(const ServerOptions& opt);
  ~PolicyServer();
  PolicyServer(const PolicyServer&) = delete;
  PolicyServer& operator=(const PolicyServer&) = delete;

  ServerCounters counters() const;
  std::string model_id() const;
  // The newest stats sample published (session 0 before the first).
  wire::PolicyServerStats last_stats() const;

  struct Impl;

 private:
  TeardownDeadline teardown_{"policy server"};  // before impl_: bounds its (DDS entities') destruction
  std::unique_ptr<Impl> impl_;
};

// The process: a PolicyServer until *opt.stop (SIGINT/SIGTERM/SIGHUP); returns the exit code.
int run_policy_server(const ServerOptions& opt);

}  // namespace casrl::policy_server
