#pragma once
// A process fleet for integration tests: learner / worker / CLI processes on a private DDS domain and a private
// run folder, an observer of their stats and heartbeats, polling waits with deadlines (never sleeps as gates).
// Every process is killed by the destructors, also when a REQUIRE fails.
#include <casrl.h>
#include <catch2/catch.hpp>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "core/subprocess.h"
#include "transport/dds.h"
#include "transport/monitor.h"

namespace casrl::testing {

namespace fs = std::filesystem;

// Every test derives its DDS domains from CASRL_TEST_DOMAIN_BASE (default 40), so parallel checkouts on one
// machine do not discover each other's fleets.
inline int domain_base() {
  const char* e = std::getenv("CASRL_TEST_DOMAIN_BASE");
  return e != nullptr ? std::atoi(e) : 40;
}

// How much slower processes run in this build: ThreadSanitizer costs 5-15x (GCC defines __SANITIZE_THREAD__ for
// -fsanitize=thread). Deadlines of waits for work that scales with the processes' speed (a fleet training to an
// update count) are multiplied by it; deadlines for a reaction (a signal, a lost session) are not.
#ifdef __SANITIZE_THREAD__
inline constexpr int kSlowdown = 10;
#else
inline constexpr int kSlowdown = 1;
#endif

// A TCP port free right now on 127.0.0.1: a plain socket (no SO_REUSEPORT, unlike the cpp-httplib server casrl once used), bound to port 0 and
// closed again before returning, so the test never keeps it listening (the monitor test's flake). Another process
// may still take it before the caller binds it; -1 when none could be had.
inline int free_loopback_port() {
  const int sock = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof addr;
  int port = -1;
  if (::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0 &&
      ::getsockname(sock, reinterpret_cast<sockaddr*>(&addr), &len) == 0) {
    port = ntohs(addr.sin_port);
  }
  ::close(sock);
  return port;
}

inline const std::string kBin = CASRL_BINARY_DIR;
inline const std::string kLearnerExe = kBin + "/learner/casrl-learner";
inline const std::string kWorkerExe = kBin + "/rollout_worker/casrl-worker";
inline const std::string kCliExe = kBin + "/tools/cli/casrl";

inline std::string slurp(const fs::path& p) {
  std::stringstream ss;
  ss << std::ifstream(p, std::ios::binary).rdbuf();
  return ss.str();
}

inline std::string tail(const std::string& s, std::size_t n = 3000) { return s.size() > n ? s.substr(s.size() - n) : s; }

class Fleet {
 public:
  // `settings`: --set overrides shared by every process (the tiny preset keeps updates fast). `secure_dir`: a
  // DDS-Security credentials folder (casrl security init): every process gets --secure, the observer is the
  // fleet's monitor identity.
  Fleet(int domain, std::string name, std::vector<std::string> settings = {}, std::string secure_dir = "")
      : domain_(domain), settings_(std::move(settings)), secure_dir_(std::move(secure_dir)) {
    dir_ = fs::temp_directory_path() / ("casrl-" + name + "-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    transport::DdsOptions opt(domain_);
    if (!secure_dir_.empty()) opt.security = transport::DdsSecurity{security::identity_files(secure_dir_, "monitor")};
    participant_ = std::make_unique<transport::Participant>(opt, "casrl-test");
    observer_ = std::make_unique<transport::FleetObserver>(*participant_, 3.0);
  }
  ~Fleet() {
    // SIGTERM first (clean exits release their shared-memory segments), SIGKILL what does not stop.
    for (auto& [k, p] : procs_) p->signal(SIGTERM);
    for (auto& [k, p] : procs_) p->wait(10);
    procs_.clear();
    // SIGKILLed processes leave /dev/shm/fastrtps_* segments behind; reclaim the dead ones.
    if (::system("command -v fastdds >/dev/null 2>&1 && fastdds shm clean >/dev/null 2>&1") != 0) {
    }
    observer_.reset();
    participant_.reset();
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  const fs::path& dir() const { return dir_; }
  fs::path run_dir() const { return dir_ / "run"; }
  transport::Participant& participant() { return *participant_; }
  transport::FleetSnapshot snapshot() const { return observer_->snapshot(); }

  std::vector<std::string> common_args() const {
    std::vector<std::string> a = {"--preset", "tiny", "--domain", std::to_string(domain_), "--no-progress"};
    for (const auto& s : settings_) a.insert(a.end(), {"--set", s});
    if (!secure_dir_.empty()) a.insert(a.end(), {"--secure", secure_dir_});
    return a;
  }

  Subprocess& start_learner(std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {kLearnerExe, "--run-dir", run_dir().string(), "--updates", "100000"};
    auto c = common_args();
    args.insert(args.end(), c.begin(), c.end());
    args.insert(args.end(), extra.begin(), extra.end());
    return start("learner", args);
  }

  Subprocess& start_worker(int id, std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {kWorkerExe, "--id", std::to_string(id), "--wait-weights", "120"};
    auto c = common_args();
    args.insert(args.end(), c.begin(), c.end());
    args.insert(args.end(), extra.begin(), extra.end());
    return start("worker-" + std::to_string(id), args);
  }

  Subprocess& start(const std::string& key, std::vector<std::string> args, const SpawnOptions& spawn = {}) {
    const fs::path log = dir_ / (key + "-" + std::to_string(++starts_) + ".log");
    logs_[key] = log;
    procs_.erase(key);
    auto [it, ok] = procs_.emplace(key, std::make_unique<Subprocess>(std::move(args), log, spawn));
    return *it->second;
  }

  Subprocess& proc(const std::string& key) { return *procs_.at(key); }
  std::string log(const std::string& key) const { return logs_.count(key) ? slurp(logs_.at(key)) : std::string(); }

  // Every line of every log that contains `needle`, as "key: line" (whole logs, not tails).
  std::string lines_with(const std::string& needle) const {
    std::string out;
    for (const auto& [k, p] : logs_) {
      const std::string text = slurp(p);
      for (std::size_t a = 0; a < text.size();) {
        std::size_t b = text.find('\n', a);
        if (b == std::string::npos) b = text.size();
        if (text.substr(a, b - a).find(needle) != std::string::npos) {
          out += k + ": " + text.substr(a, b - a) + "\n";
        }
        a = b + 1;
      }
    }
    return out;
  }

  // Every log, for failure messages.
  std::string all_logs() const {
    std::string out;
    for (const auto& [k, p] : logs_) out += "----- " + k + " (" + p.string() + ")\n" + tail(slurp(p)) + "\n";
    return out;
  }

  // Polls `pred` on snapshots every 20 ms until it holds or `timeout_s` passes.
  bool wait_for(const std::function<bool(const transport::FleetSnapshot&)>& pred, double timeout_s) const {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < deadline) {
      if (pred(observer_->snapshot())) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return pred(observer_->snapshot());
  }

  static std::int64_t update(const transport::FleetSnapshot& s) { return s.learner ? s.learner->update() : -1; }
  static std::int64_t version(const transport::FleetSnapshot& s, std::uint32_t worker) {
    auto it = s.workers.find(worker);
    return it == s.workers.end() ? -1 : it->second.status.policy_version();
  }

 private:
  int domain_;
  std::vector<std::string> settings_;
  std::string secure_dir_;
  fs::path dir_;
  std::unique_ptr<transport::Participant> participant_;
  std::unique_ptr<transport::FleetObserver> observer_;
  std::map<std::string, std::unique_ptr<Subprocess>> procs_;
  std::map<std::string, fs::path> logs_;
  int starts_ = 0;
};

}  // namespace casrl::testing
