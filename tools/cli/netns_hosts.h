#pragma once
// Test "hosts" in Linux network namespaces, laid out as tests/integration/netns_fleet_test.sh does: one switch
// namespace holding a bridge (multicast blocked, so DDS discovery goes through a Discovery Server), one learner host
// and one host per worker, each with eth0 (a veth to the bridge) on a private /24 and lo up. Nothing is created in
// the caller's namespace; the destructor kills whatever still runs in them (but the caller) and deletes them.
// Needs root (CAP_SYS_ADMIN, CAP_NET_ADMIN); the constructor throws NetnsUnavailable when the machine forbids it.
#include <filesystem>
#include <string>
#include <vector>

#include "core/error.h"

namespace casrl::cli {

// The machine (or container) does not allow creating network namespaces, bridges or veths: a reason to skip.
class NetnsUnavailable : public Error {
 public:
  using Error::Error;
};

class NetnsHosts {
 public:
  // Namespaces casrl-chaos-<pid>-{sw,l,w1..wK}; `log` collects the output of every `ip` command.
  NetnsHosts(int workers, std::filesystem::path log);
  ~NetnsHosts();
  NetnsHosts(const NetnsHosts&) = delete;
  NetnsHosts& operator=(const NetnsHosts&) = delete;

  const std::string& learner_ns() const { return learner_ns_; }
  std::string worker_ns(int worker) const;
  // For `casrl fleet up --worker-netns`: the worker namespace name with {} for the id.
  std::string worker_ns_pattern() const { return prefix_ + "w{}"; }
  const std::string& learner_ip() const { return learner_ip_; }
  // Moves the calling thread (and so every process and thread it starts afterwards) into the learner host.
  void enter_learner_host();
  // `ip -n WORKER_NS link set eth0 down|up`: cuts / restores that worker host's only link.
  void set_worker_link(int worker, bool up);
  // Pids of processes inside a worker host (`ip netns pids`).
  std::vector<int> worker_pids(int worker) const;

 private:
  void ip(const std::vector<std::string>& args) const;  // throws Error naming the command and its output
  // Runs `ip ARGS`, returns its output; *rc 0 on success; *child (if given) the pid the command ran as.
  std::string ip_capture(const std::vector<std::string>& args, int* rc, int* child = nullptr) const;
  void remove_stale() const;
  std::string ip_exe_;
  std::filesystem::path log_;
  std::string prefix_;  // casrl-chaos-<pid>-
  std::string sw_ns_, learner_ns_, learner_ip_;
  int workers_ = 0;
  std::vector<std::string> created_;
};

}  // namespace casrl::cli
