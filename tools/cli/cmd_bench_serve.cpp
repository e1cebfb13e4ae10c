// `casrl bench serve --robots 1,4,32,128`: request -> reply latency and decisions/s of the policy server over DDS
// (a casrl-policy-server process on this machine), next to the in-process casrl::policy call on the same states.
// R robots ask in lockstep, as a world steps: R requests, wait for R replies, repeat. Latency is the client's
// round trip. Repetitions alternate DDS and in-process runs; medians are reported.
#include <casrl_ros.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <filesystem>

#include "commands.h"
#include "config/checkpoint.h"
#include "config/config.h"
#include "core/error.h"
#include "core/subprocess.h"
#include "policy/policy_internal.h"
#include "policy/policy_wire.h"
#include "rl/learner_core.h"
#include "sim/scenario.h"
#include "security/pki.h"
#include "transport/dds.h"
#include "transport/rpc.h"

namespace casrl::cli {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using ActRequest = casrl_msgs::srv::dds_::Act_Request_;
using ActReply = casrl_msgs::srv::dds_::Act_Response_;

namespace {

double pct(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5)];
}

double median(std::vector<double> v) { return pct(std::move(v), 0.5); }

// R robots on a circle, each sensing its `k` nearest neighbours.
std::vector<policy::RobotState> bench_states(int r, int k) {
  sim::World w;
  w.reset(sim::demo_circle(std::max(2, r), std::max(4.0, 0.35 * r)));
  std::vector<policy::RobotState> out;
  for (int i = 0; i < r; ++i) {
    policy::RobotState s = policy::state_of(w, i);
    std::sort(s.neighbours.begin(), s.neighbours.end(), [&](const auto& a, const auto& b) {
      return std::hypot(a.x_m - s.x_m, a.y_m - s.y_m) < std::hypot(b.x_m - s.x_m, b.y_m - s.y_m);
    });
    if (static_cast<int>(s.neighbours.size()) > k) s.neighbours.resize(static_cast<std::size_t>(k));
    out.push_back(std::move(s));
  }
  return out;
}

struct DdsRun {
  std::vector<double> latency_s;
  double decisions_per_s = 0;
  double mean_batch = 0;
};

DdsRun run_dds(transport::ServiceClient<ActRequest, ActReply>& client, const std::vector<policy::RobotState>& states,
               double seconds) {
  DdsRun out;
  std::vector<ActRequest> rq(states.size());
  for (std::size_t i = 0; i < states.size(); ++i) policy::to_wire(states[i], static_cast<std::uint32_t>(i), "", rq[i]);
  std::vector<std::int64_t> seq(states.size());
  std::vector<Clock::time_point> sent(states.size());
  std::uint64_t n = 0, batch_sum = 0;
  const auto t0 = Clock::now();
  while (Clock::now() - t0 < std::chrono::duration<double>(seconds)) {
    for (std::size_t i = 0; i < states.size(); ++i) {
      sent[i] = Clock::now();
      seq[i] = client.send(rq[i]);
      if (seq[i] == 0) throw Error("request refused by DDS");
    }
    for (std::size_t i = 0; i < states.size(); ++i) {
      ActReply rep;
      if (!client.wait(seq[i], rep, 10)) throw Error("the policy server did not answer within 10 s");
      if (rep.error_code() > 1) throw Error("refused: " + rep.error_message());
      out.latency_s.push_back(std::chrono::duration<double>(Clock::now() - sent[i]).count());
      batch_sum += rep.batch_size();
      ++n;
    }
  }
  const double el = std::chrono::duration<double>(Clock::now() - t0).count();
  out.decisions_per_s = static_cast<double>(n) / el;
  out.mean_batch = n > 0 ? static_cast<double>(batch_sum) / static_cast<double>(n) : 0;
  return out;
}

// In process: one batched act() over the R states (what the server does per batch), and R single calls.
std::pair<double, double> run_local(policy::Policy& p, const std::vector<policy::RobotState>& states, double seconds) {
  std::vector<policy::Decision> out(states.size());
  std::uint64_t n = 0;
  auto t0 = Clock::now();
  while (Clock::now() - t0 < std::chrono::duration<double>(seconds / 2)) {
    p.act(states, out);
    n += states.size();
  }
  const double batched = std::chrono::duration<double>(Clock::now() - t0).count() / static_cast<double>(n);
  n = 0;
  t0 = Clock::now();
  while (Clock::now() - t0 < std::chrono::duration<double>(seconds / 2)) {
    for (const auto& s : states) p.act(s);
    n += states.size();
  }
  const double single = std::chrono::duration<double>(Clock::now() - t0).count() / static_cast<double>(n);
  return {batched, single};
}

// One policy server process and this process's client of it; `secure`: both with the fleet's credentials (the
// server as policy-server, the client as robot-0).
struct ServedEndpoint {
  std::unique_ptr<Subprocess> server;
  std::unique_ptr<transport::Participant> participant;
  std::unique_ptr<transport::ServiceClient<ActRequest, ActReply>> client;

  ServedEndpoint(const fs::path& ckpt, int domain, double window_us, double quiet_us, const std::string& secure,
                 const fs::path& log) {
    std::vector<std::string> args = {find_sibling_exe("casrl-policy-server"), "--checkpoint", ckpt.string(),
                                     "--domain", std::to_string(domain), "--batch-window-us",
                                     fmt::format("{}", window_us), "--batch-quiet-us", fmt::format("{}", quiet_us)};
    transport::DdsOptions opt(domain);
    if (!secure.empty()) {
      args.insert(args.end(), {"--secure", fs::absolute(secure).string()});
      opt.security = transport::DdsSecurity{security::identity_files(secure, "robot-0")};
    }
    server = std::make_unique<Subprocess>(args, log);
    participant = std::make_unique<transport::Participant>(opt, secure.empty() ? "casrl-bench-serve" : "casrl-robot-0");
    client = std::make_unique<transport::ServiceClient<ActRequest, ActReply>>(*participant, transport::Service::kAct);
    if (!client->wait_for_server(60)) throw Error("the policy server did not come up; see " + log.string());
  }
  ~ServedEndpoint() {
    client.reset();
    participant.reset();
    server->signal(SIGTERM);
    server->wait(10);
  }
};

struct Medians {
  std::vector<double> p50, p99, rate, batch;
  void add(const DdsRun& d) {
    p50.push_back(pct(d.latency_s, 0.5));
    p99.push_back(pct(d.latency_s, 0.99));
    rate.push_back(d.decisions_per_s);
    batch.push_back(d.mean_batch);
  }
};

}  // namespace

void run_serve_bench(const std::string& preset, const std::string& checkpoint, const std::vector<int>& robots, int reps,
                     double seconds, int domain, double window_us, const std::string& secure, double quiet_us) {
  const fs::path dir = fs::temp_directory_path() / ("casrl-bench-serve-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  fs::path ckpt = checkpoint;
  const bool trained = preset == "cpu" && !ckpt.empty() && fs::exists(ckpt);
  if (!trained) {
    // Untrained weights of the preset: the forward pass costs the same.
    const config::TrainConfig cfg = config::compose(preset, "", {});
    rl::LearnerCore core(cfg);
    ckpt = dir / (preset + ".ckpt");
    config::write_checkpoint(ckpt, core.checkpoint(0, config::RunningStats{}, 0));
  }
  policy::Policy local = policy::Policy::from_checkpoint(ckpt.string());
  // --secure: a second, secured server on the next domain; every repetition runs plain, secured, in-process.
  ServedEndpoint plain(ckpt, domain, window_us, quiet_us, "", dir / "server.log");
  std::unique_ptr<ServedEndpoint> secured;
  if (!secure.empty()) secured = std::make_unique<ServedEndpoint>(ckpt, domain + 1, window_us, quiet_us, secure, dir / "server-secure.log");
  fmt::print("policy server over DDS (UDPv4 loopback, one host) vs in-process casrl::policy; {} ({}), "
             "batch window {:.0f} us (closed after {:.0f} us without requests); {} s per run, median of {} alternating runs{}\n",
             trained ? "checkpoint " + ckpt.string() : "untrained weights of preset " + preset, local.encoder(), window_us, quiet_us, seconds, reps,
             secured ? "; secured = DDS-Security (AES-GCM, the fleet's governance), robot-0 -> policy-server" : "");
  fmt::print("{:>6} {:>10} {:>10} {:>14} {:>7} | {:>16} {:>16}", "robots", "p50 us", "p99 us", "decisions/s",
             "batch", "in-proc batch us", "in-proc single us");
  if (secured) fmt::print(" | {:>11} {:>11} {:>14} {:>7} {:>9}", "sec p50 us", "sec p99 us", "sec dec/s", "batch", "sec/plain");
  fmt::print("\n");
  for (int r : robots) {
    if (r < 1) throw UsageError("--robots: counts must be >= 1");
    const auto states = bench_states(r, local.max_neighbours());
    run_dds(*plain.client, states, 0.3);  // warm-up
    if (secured) run_dds(*secured->client, states, 0.3);
    Medians mp, ms;
    std::vector<double> lb, ls;
    for (int k = 0; k < reps; ++k) {
      mp.add(run_dds(*plain.client, states, seconds));
      if (secured) ms.add(run_dds(*secured->client, states, seconds));
      const auto [b, s] = run_local(local, states, std::min(2.0, seconds));
      lb.push_back(b);
      ls.push_back(s);
    }
    fmt::print("{:>6} {:>10.0f} {:>10.0f} {:>14.0f} {:>7.1f} | {:>16.1f} {:>16.1f}", r, 1e6 * median(mp.p50),
               1e6 * median(mp.p99), median(mp.rate), median(mp.batch), 1e6 * median(lb), 1e6 * median(ls));
    if (secured) {
      fmt::print(" | {:>11.0f} {:>11.0f} {:>14.0f} {:>7.1f} {:>9.2f}", 1e6 * median(ms.p50), 1e6 * median(ms.p99),
                 median(ms.rate), median(ms.batch), median(ms.rate) / std::max(1e-9, median(mp.rate)));
    }
    fmt::print("\n");
    std::fflush(stdout);
  }
  secured.reset();
  std::error_code ec;
  fs::remove_all(dir, ec);
}

}  // namespace casrl::cli
