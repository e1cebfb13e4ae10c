// `casrl bench fleet`: samples/s consumed by the learner with K workers over DDS against the in-process
// `casrl train`, same configuration, side by side in one run (medians over steady-state updates).
// `casrl bench dds`: weight broadcast to P worker processes (write -> every reader acknowledged, and
// write -> decoded in each reader) against a memcpy of the same bytes; trajectory throughput into a learner-style
// reader (validated and decoded). `casrl bench dds-peer` is the child process both use.
#include <casrl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "commands.h"
#include "config/config.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/signals.h"
#include "core/subprocess.h"
#include "core/teardown_deadline.h"
#include "rl/learner_core.h"
#include "security/pki.h"
#include "sim/action.h"
#include "snn/net.h"
#include "transport/channels.h"
#include "transport/codec.h"
#include "transport/dds.h"

namespace casrl::cli {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

std::string self_exe() { return fs::read_symlink("/proc/self/exe").string(); }

// Columns of a CSV file with a header line.
std::map<std::string, std::vector<double>> read_csv(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw InputError("cannot read " + p.string());
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) names.push_back(c);
  std::map<std::string, std::vector<double>> cols;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::size_t i = 0;
    for (std::string c; std::getline(ls, c, ',') && i < names.size(); ++i) {
      cols[names[i]].push_back(c.empty() || c == "nan" ? 0.0 : std::stod(c));
    }
  }
  return cols;
}

void run_checked(std::vector<std::string> args, const fs::path& log) {
  Subprocess p(std::move(args), log);
  const auto st = p.wait(24 * 3600.0);
  if (!st || !exited_ok(*st)) {
    throw Error("benchmark step failed (" + describe_status(st.value_or(-1)) + "); see " + log.string());
  }
}

void bench_fleet(const DdsBenchArgs& a) {
  const fs::path dir = a.out_dir.empty() ? fs::temp_directory_path() / ("casrl-bench-fleet-" + std::to_string(getpid()))
                                         : fs::path(a.out_dir);
  fs::remove_all(dir);
  ensure_writable_dir(dir);
  const config::TrainConfig cfg = config::compose(a.preset, "", a.overrides);
  const int mem = cfg.ppo().memory_size();
  const int skip = std::min<int>(3, static_cast<int>(a.updates) / 3);
  std::vector<std::string> sets;
  for (const auto& o : a.overrides) sets.insert(sets.end(), {"--set", o});
  fmt::print("learner throughput: preset {}, {} updates of {} transitions each (first {} skipped), threads {}, "
             "fleet prefetch {}; median over {} interleaved repetitions of each run's median per-update rate\n",
             a.preset, a.updates, mem, skip, cfg.threads(), a.prefetch, a.reps);
  fmt::print("{:<22} {:>10} {:>7} {:>9} {:>10} {:>9} {:>7} {:>9}\n", "configuration", "samples/s", "ratio",
             "update s", "collect s", "lag mean", "stale", "overflow");
  // Interleaved repetitions (in process, then each K), so slow drifts of the machine hit every configuration.
  struct Row {
    std::vector<double> rate, upd, wait, lag, stale, overflow;
  };
  std::map<int, Row> rows;  // 0: in process
  for (int rep = 0; rep < a.reps; ++rep) {
    const fs::path base_dir = dir / fmt::format("inproc-{}", rep);
    std::vector<std::string> targs = {self_exe(), "train", "--preset", a.preset, "--updates", std::to_string(a.updates),
                                      "--run-dir", base_dir.string(), "--set", "eval_episodes=0"};
    targs.insert(targs.end(), sets.begin(), sets.end());
    run_checked(targs, dir / fmt::format("inproc-{}.log", rep));
    auto t = read_csv(base_dir / "train_log.csv");
    rows[0].rate.push_back(median({t["samples_per_s"].begin() + skip, t["samples_per_s"].end()}));
    rows[0].upd.push_back(median({t["update_s"].begin() + skip, t["update_s"].end()}));
    rows[0].wait.push_back(median({t["collect_s"].begin() + skip, t["collect_s"].end()}));
    std::vector<int> configs;  // K plain, then -K secured (interleaved in each repetition)
    for (int k : a.workers) {
      configs.push_back(k);
      if (!a.secure.empty()) configs.push_back(-k);
    }
    for (int kk : configs) {
      const int k = std::abs(kk);
      const fs::path run = dir / fmt::format("fleet{}{}-{}", kk < 0 ? "sec" : "", k, rep);
      std::vector<std::string> fargs = {self_exe(), "fleet", "up", "--workers", std::to_string(k), "--preset",
                                        a.preset, "--updates", std::to_string(a.updates), "--run-dir", run.string(),
                                        "--domain", std::to_string(a.domain), "--prefetch", std::to_string(a.prefetch)};
      if (kk < 0) fargs.insert(fargs.end(), {"--secure", fs::absolute(a.secure).string()});
      fargs.insert(fargs.end(), sets.begin(), sets.end());
      run_checked(fargs, dir / fmt::format("fleet{}{}-{}.log", kk < 0 ? "sec" : "", k, rep));
      auto l = read_csv(run / "learner_log.csv");
      std::vector<double> r;
      for (std::size_t i = static_cast<std::size_t>(skip) + 1; i < l["wall_s"].size(); ++i) {
        const double dt = l["wall_s"][i] - l["wall_s"][i - 1];
        r.push_back((l["samples"][i] - l["samples"][i - 1]) / std::max(1e-9, dt));
      }
      Row& row = rows[kk];
      row.rate.push_back(median(r));
      row.upd.push_back(median({l["update_s"].begin() + skip, l["update_s"].end()}));
      row.wait.push_back(median({l["wait_s"].begin() + skip, l["wait_s"].end()}));
      row.lag.push_back(median({l["lag_mean"].begin() + skip, l["lag_mean"].end()}));
      row.stale.push_back(l["dropped_stale"].back());
      row.overflow.push_back(l["dropped_overflow"].back());
    }
  }
  const double base = median(rows[0].rate);
  fmt::print("{:<22} {:>10.0f} {:>7.2f} {:>9.3f} {:>10.4f} {:>9} {:>7} {:>9}\n", "casrl train (1 proc)", base, 1.0,
             median(rows[0].upd), median(rows[0].wait), "-", "-", "-");
  for (int k : a.workers) {
    for (int kk : {k, -k}) {
      if (rows.count(kk) == 0) continue;
      const Row& row = rows[kk];
      const double m = median(row.rate);
      fmt::print("{:<22} {:>10.0f} {:>7.2f} {:>9.3f} {:>10.4f} {:>9.2f} {:>7.0f} {:>9.0f}\n",
                 fmt::format("DDS{}, {} worker(s)", kk < 0 ? " secured" : "", k), m, m / std::max(1e-9, base),
                 median(row.upd), median(row.wait), median(row.lag), median(row.stale), median(row.overflow));
      if (kk < 0) {
        fmt::print("{:<22} secured / plain samples/s = {:.2f}\n", "", m / std::max(1e-9, median(rows[k].rate)));
      }
    }
  }
  fmt::print("collect s: in process the rollout's collection time per update; over DDS the learner's wait from\n"
             "publishing weights to a full memory (worker collection + both DDS trips). (runs and logs in {})\n",
             dir.string());
}

// ---------------------------------------------------------------------------------------------------------------
rl::Weights preset_weights(const std::string& preset) {
  const config::TrainConfig cfg = config::preset(preset);
  auto actor = snn::make_actor<float>(cfg.actor().encoder(), config::actor_config(cfg));
  auto critic = snn::make_critic<float>(cfg.critic().kind(), config::critic_config(cfg));
  SplitMix64 rng(5);
  actor->init(rng);
  critic->init(rng);
  rl::Weights w;
  w.actor = actor->params();
  w.critic = critic->params();
  return w;
}

struct DdsResult {
  double ack_ms = 0, decoded_ms = 0;
  std::map<int, double> traj_per_s, traj_p50_ms, traj_p99_ms;  // by publisher count
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

// What every pass shares: where the peers log, how they join (credentials), and the weights' schema.
struct DdsPass {
  const DdsBenchArgs& a;
  transport::Participant& participant;
  fs::path dir;
  std::vector<std::string> peer_sec;
  const char* mode;
  std::uint64_t net;
};

// Weights: P peers (separate processes) each decode every version as a worker does. Each phase bounds the teardown
// of its own entities (core/teardown_deadline.h): a blocked deletion would otherwise hang the benchmark.
void bench_weights(const DdsPass& pass, DdsResult& res) {
  const DdsBenchArgs& a = pass.a;
  const fs::path& dir = pass.dir;
  const int domain = a.domain;
  const rl::Weights w = preset_weights(a.preset);
  const std::size_t bytes = (w.actor.count() + w.critic.count()) * sizeof(float);
  TeardownDeadline teardown("casrl bench dds (weights)");
  std::vector<std::unique_ptr<Subprocess>> peers;  // stopped after the publisher is gone
  transport::WeightPublisher pub(pass.participant, 1, pass.net, 0);
  TeardownArm arm_teardown(teardown);
  report_errors_now([&] {
    for (int i = 0; i < a.peers; ++i) {
      std::vector<std::string> v{self_exe(), "bench", "dds-peer", "--role", "weights", "--preset", a.preset,
                                 "--domain", std::to_string(domain), "--id", std::to_string(i + 1)};
      v.insert(v.end(), pass.peer_sec.begin(), pass.peer_sec.end());
      peers.push_back(std::make_unique<Subprocess>(v, dir / fmt::format("weights-peer{}.log", i)));
    }
    if (!transport::wait_until([&] { return pub.matched() >= a.peers; }, 60)) {
      throw Error("weight peers did not match within 60 s");
    }
    std::vector<double> ack_ms;
    for (int v = 0; v <= a.versions; ++v) {
      const auto t0 = Clock::now();
      pub.publish(v, w.actor, w.critic);
      if (!pub.wait_acked(30)) throw Error(fmt::format("weights v{} not acknowledged by every peer", v));
      if (v >= 1) ack_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
    for (auto& p : peers) p->stop(10);
    // Per version: the slowest peer's write -> decoded latency.
    std::map<int, double> worst;
    for (int i = 0; i < a.peers; ++i) {
      std::ifstream in(dir / fmt::format("weights-peer{}.log", i));
      for (std::string line; std::getline(in, line);) {
        int v = 0;
        double us = 0;
        const auto pos = line.find("recv v=");
        if (pos != std::string::npos && std::sscanf(line.c_str() + pos, "recv v=%d latency_us=%lf", &v, &us) == 2 &&
            v >= 1) {
          worst[v] = std::max(worst[v], us / 1000.0);
        }
      }
    }
    std::vector<double> dec;
    for (const auto& [v, ms] : worst) dec.push_back(ms);
    std::vector<char> src(bytes, 1), dst(bytes, 0);
    std::vector<double> cp;
    for (int i = 0; i < 21; ++i) {
      const auto t0 = Clock::now();
      std::memcpy(dst.data(), src.data(), bytes);
      cp.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      src[static_cast<std::size_t>(i)] = dst[bytes - 1 - static_cast<std::size_t>(i)];  // keep the copy observable
    }
    const double memcpy_ms = median(cp);
    res.ack_ms = median(ack_ms);
    res.decoded_ms = median(dec);
    fmt::print("{}weights broadcast: preset {} ({:.2f} MiB), {} peer processes, {} versions (median; v0 = warm-up)\n",
               pass.mode, a.preset, static_cast<double>(bytes) / (1024.0 * 1024.0), a.peers, a.versions);
    fmt::print("  write -> every peer acknowledged   {:8.2f} ms  ({:.1f}x memcpy)\n", median(ack_ms),
               median(ack_ms) / memcpy_ms);
    fmt::print("  write -> decoded in the slowest peer {:6.2f} ms  ({:.1f}x memcpy; {} of {} versions seen)\n",
               median(dec), median(dec) / memcpy_ms, dec.size(), a.versions);
    fmt::print("  memcpy of the same bytes            {:8.3f} ms\n", memcpy_ms);
  });
}

constexpr double kTrajStartMargin_s = 3.0;  // from launching the trajectory peers to their common start

// Trajectories: K publisher processes flat out (or paced) into one learner-style reader (validate + decode every
// batch).
void bench_trajectories(const DdsPass& pass, int k, DdsResult& res) {
  const DdsBenchArgs& a = pass.a;
  const fs::path& dir = pass.dir;
  const int domain = a.domain;
  std::mutex mu;
  std::uint64_t batches = 0, transitions = 0, bytes_in = 0, rejected = 0;
  Clock::time_point first{}, last{};
  std::vector<double> latency_ms;
  transport::DecodeLimits lim;
  lim.net_hash = pass.net;
  lim.num_actions = sim::kNumActions;
  TeardownDeadline teardown("casrl bench dds (trajectories)");
  transport::Reader<wire::TrajectoryBatch> reader(pass.participant, transport::Topic::kTrajectories,
                                                  [&](wire::TrajectoryBatch& b) {
                                                    const auto r = transport::decode_batch(b, lim);
                                                    std::lock_guard<std::mutex> lock(mu);
                                                    const auto now = Clock::now();
                                                    if (batches == 0) first = now;
                                                    last = now;
                                                    ++batches;
                                                    rejected += r.reject == transport::Reject::kNone ? 0 : 1;
                                                    transitions += static_cast<std::uint64_t>(r.transitions);
                                                    bytes_in += transport::batch_payload_bytes(b);
                                                    latency_ms.push_back(
                                                        static_cast<double>(transport::monotonic_ns() - b.send_time_ns()) / 1e6);
                                                  });
  TeardownArm arm_teardown(teardown);
  report_errors_now([&] {
    // The publishers start sending together, once all have matched (process start and discovery take ~1 s
    // each): staggered, the aggregate rate would be spread over a longer span than they send together.
    const std::int64_t start_ns = transport::monotonic_ns() + static_cast<std::int64_t>(kTrajStartMargin_s * 1e9);
    std::vector<std::unique_ptr<Subprocess>> pubs;
    for (int i = 0; i < k; ++i) {
      std::vector<std::string> v{self_exe(), "bench", "dds-peer", "--role", "traj", "--preset", a.preset, "--domain",
                                 std::to_string(domain), "--seconds", fmt::format("{}", a.seconds), "--id",
                                 std::to_string(i + 1), "--rate", fmt::format("{}", a.rate), "--batch-kib",
                                 std::to_string(a.batch_kib), "--start-ns", std::to_string(start_ns)};
      v.insert(v.end(), pass.peer_sec.begin(), pass.peer_sec.end());
      pubs.push_back(std::make_unique<Subprocess>(v, dir / fmt::format("traj{}-peer{}.log", k, i)));
    }
    std::uint64_t sent = 0;
    int late = 0;
    for (int i = 0; i < k; ++i) {
      const auto st = pubs[static_cast<std::size_t>(i)]->wait(a.seconds + 120);
      if (!st || !exited_ok(*st)) throw Error("trajectory peer failed; see its log in " + dir.string());
      std::ifstream in(dir / fmt::format("traj{}-peer{}.log", k, i));
      for (std::string line; std::getline(in, line);) {
        unsigned long long s = 0;
        const auto pos = line.find("sent transitions=");
        if (pos != std::string::npos && std::sscanf(line.c_str() + pos, "sent transitions=%llu", &s) == 1) sent += s;
        if (line.find("started late") != std::string::npos) ++late;
      }
    }
    if (late > 0) {
      spdlog::warn("{} of {} trajectory peers matched after the common start ({:.0f} s margin): the rate below spans "
                   "a staggered start",
                   late, k, kTrajStartMargin_s);
    }
    transport::wait_until([&] { std::lock_guard<std::mutex> lock(mu); return transitions >= sent; }, 5);
    std::lock_guard<std::mutex> lock(mu);
    const double el = std::max(1e-9, std::chrono::duration<double>(last - first).count());
    res.traj_per_s[k] = static_cast<double>(transitions) / el;
    res.traj_p50_ms[k] = percentile(latency_ms, 0.5);
    res.traj_p99_ms[k] = percentile(latency_ms, 0.99);
    fmt::print("{}trajectories: {} publisher process(es), {} KiB batches, {}, {:.0f} s: {:.0f} transitions/s, {:.0f} MB/s, "
               "{:.0f} batches/s into one validating reader; received {:.1f}% of sent, {} rejected; batch latency "
               "p50 {:.2f} ms p99 {:.2f} ms\n",
               pass.mode, k, a.batch_kib, a.rate > 0 ? fmt::format("paced {:.0f} transitions/s each", a.rate) : "flat out", a.seconds, static_cast<double>(transitions) / el, static_cast<double>(bytes_in) / el / 1e6,
               static_cast<double>(batches) / el, sent ? 100.0 * static_cast<double>(transitions) / static_cast<double>(sent) : 0.0,
               rejected, res.traj_p50_ms[k], res.traj_p99_ms[k]);
  });
}

// One pass of the weights + trajectories benchmark; `secured`: every participant with the fleet's credentials
// in a.secure (this process as the learner, peer i as worker-i).
DdsResult bench_dds_once(const DdsBenchArgs& a, bool secured) {
  DdsResult res;
  const fs::path dir = fs::temp_directory_path() / ("casrl-bench-dds-" + std::to_string(getpid()));
  fs::remove_all(dir);
  ensure_writable_dir(dir);
  transport::DdsOptions dopt(a.domain);
  std::vector<std::string> peer_sec;
  if (secured) {
    dopt.security = transport::DdsSecurity{security::identity_files(a.secure, "learner")};
    peer_sec = {"--secure", fs::absolute(a.secure).string()};
  }
  TeardownDeadline teardown("casrl bench dds");
  transport::Participant participant(dopt, "casrl-bench");
  TeardownArm arm_teardown(teardown);
  report_errors_now([&] {
    const DdsPass pass{a, participant, dir, peer_sec, secured ? "[secured] " : "", rl::net_hash(config::preset(a.preset))};
    bench_weights(pass, res);
    for (int k : a.workers) bench_trajectories(pass, k, res);
  });
  fs::remove_all(dir);
  return res;
}

// Plain only, or (--secure) plain and secured alternately a.reps times, then the medians side by side.
void bench_dds(const DdsBenchArgs& a) {
  if (a.secure.empty()) {
    bench_dds_once(a, false);
    return;
  }
  std::vector<DdsResult> plain, sec;
  for (int rep = 0; rep < a.reps; ++rep) {
    plain.push_back(bench_dds_once(a, false));
    sec.push_back(bench_dds_once(a, true));
  }
  auto med = [](const std::vector<DdsResult>& v, auto get) {
    std::vector<double> x;
    for (const auto& r : v) x.push_back(get(r));
    return median(x);
  };
  fmt::print("\nplain vs DDS-Security (governance: discovery, liveliness, metadata and payload ENCRYPT), median of {} "
             "alternating repetitions:\n",
             a.reps);
  fmt::print("{:<44} {:>10} {:>10} {:>7}\n", "", "plain", "secured", "ratio");
  auto row = [&](const std::string& name, double p, double s) {
    fmt::print("{:<44} {:>10.2f} {:>10.2f} {:>7.2f}\n", name, p, s, s / std::max(1e-9, p));
  };
  row("weights write -> all acked (ms)", med(plain, [](const DdsResult& r) { return r.ack_ms; }),
      med(sec, [](const DdsResult& r) { return r.ack_ms; }));
  row("weights write -> decoded, slowest peer (ms)", med(plain, [](const DdsResult& r) { return r.decoded_ms; }),
      med(sec, [](const DdsResult& r) { return r.decoded_ms; }));
  for (int k : a.workers) {
    row(fmt::format("trajectories, {} pub: transitions/s", k),
        med(plain, [k](const DdsResult& r) { return r.traj_per_s.at(k); }),
        med(sec, [k](const DdsResult& r) { return r.traj_per_s.at(k); }));
    row(fmt::format("trajectories, {} pub: batch latency p50 (ms)", k),
        med(plain, [k](const DdsResult& r) { return r.traj_p50_ms.at(k); }),
        med(sec, [k](const DdsResult& r) { return r.traj_p50_ms.at(k); }));
    row(fmt::format("trajectories, {} pub: batch latency p99 (ms)", k),
        med(plain, [k](const DdsResult& r) { return r.traj_p99_ms.at(k); }),
        med(sec, [k](const DdsResult& r) { return r.traj_p99_ms.at(k); }));
  }
}

// The trajectory peer's work: paced segments to the benchmark's reader, then its counters on stdout.
void run_traj_peer(const DdsBenchArgs& a, transport::TrajectoryPublisher& pub, const std::atomic<bool>& stop) {
  if (!transport::wait_until([&] { return pub.matched() >= 1; }, 60, &stop)) throw Error("no reader matched");
  const std::int64_t late_ns = transport::monotonic_ns() - a.start_ns;
  if (a.start_ns > 0 && late_ns > 0) {
    fmt::print("started late by {:.0f} ms\n", static_cast<double>(late_ns) / 1e6);
  } else {
    transport::wait_until([&] { return transport::monotonic_ns() >= a.start_ns; }, 60, &stop);
  }
  // A realistic segment: 32 steps with 3 observed others each.
  rl::Segment seg;
  seg.worker_id = static_cast<std::uint32_t>(a.id);
  for (int i = 0; i < 32; ++i) {
    rl::Transition t;
    t.host = {0.5f, 0.1f, 0.2f, 0.3f};
    t.n = 3;
    t.other.assign(21, 0.25f);
    t.action = i % sim::kNumActions;
    seg.steps.push_back(t);
  }
  const auto t0 = Clock::now();
  std::uint64_t pushed = 0;
  while (!stop.load()) {
    const double el = std::chrono::duration<double>(Clock::now() - t0).count();
    if (el >= a.seconds) break;
    if (a.rate > 0 && static_cast<double>(pushed) > a.rate * el) {  // paced: transitions per second
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      continue;
    }
    rl::Segment s = seg;
    pub.push(std::move(s));
    pushed += seg.steps.size();
  }
  pub.flush();
  pub.wait_acked(10);
  fmt::print("sent transitions={} batches={} write_failures={}\n", pub.transitions_sent(), pub.batches_sent(),
             pub.write_failures());
}

void bench_peer(const DdsBenchArgs& a) {
  std::atomic<bool>& stop = install_stop_handlers();
  if (!a.secure.empty()) transport::set_process_security(a.secure, "worker-" + std::to_string(a.id));
  TeardownDeadline teardown("casrl bench dds (peer)");  // the benchmark waits on its peers: their teardown is bounded
  transport::Participant participant({a.domain}, "casrl-bench-peer");
  const config::TrainConfig cfg = config::preset(a.preset);
  const std::uint64_t net = rl::net_hash(cfg);
  if (a.role == "weights") {
    rl::Weights into = preset_weights(a.preset);
    std::mutex mu;
    transport::Reader<wire::PolicyWeights> reader(participant, transport::Topic::kWeights,
                                                  [&](wire::PolicyWeights& w) {
                                                    const std::string err = transport::decode_weights(w, net, into);
                                                    const double us =
                                                        static_cast<double>(transport::monotonic_ns() - w.send_time_ns()) / 1e3;
                                                    std::lock_guard<std::mutex> lock(mu);
                                                    if (!err.empty()) {
                                                      fmt::print("error {}\n", err);
                                                    } else {
                                                      fmt::print("recv v={} latency_us={:.1f}\n", w.version(), us);
                                                    }
                                                    std::fflush(stdout);
                                                  });
    TeardownArm arm_teardown(teardown);
    while (!stop.load()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    return;
  }
  if (a.role != "traj") throw UsageError("--role must be weights or traj");
  transport::TrajectoryPublisherOptions po;
  po.worker_id = static_cast<std::uint32_t>(a.id);
  po.worker_session = static_cast<std::uint64_t>(getpid());
  po.net_hash = net;
  po.batch_bytes = a.batch_kib * 1024;
  transport::TrajectoryPublisher pub(participant, po);
  TeardownArm arm_teardown(teardown);
  report_errors_now([&] { run_traj_peer(a, pub, stop); });
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// `casrl bench train`: the same `casrl train` configuration with this binary and a baseline (a binary, or a commit
// built in a temporary folder), alternating runs, median over the runs of each run's median samples/s.

std::string build_commit(const std::string& commit, const fs::path& dir) {
  const fs::path src = fs::path(self_exe()).parent_path();  // build/<preset>/tools/cli
  const fs::path checkout = dir / "src";
  const std::string root = (src / ".." / ".." / ".." / "..").lexically_normal().string();
  fmt::print("building {} in {} (through /tmp/casrl-build.lock)...\n", commit, checkout.string());
  run_checked({"git", "-C", root, "worktree", "add", "--detach", checkout.string(), commit}, dir / "worktree.log");
  run_checked({"cmake", "-S", checkout.string(), "-B", (checkout / "build").string(), "-DCMAKE_BUILD_TYPE=Release",
               "-DCASRL_BUILD_BENCH=OFF", "-G", "Unix Makefiles"},
              dir / "configure.log");
  run_checked({"flock", "/tmp/casrl-build.lock", "cmake", "--build", (checkout / "build").string(), "-j2", "--target",
               "casrl_cli"},  // the CLI's target; its file is named casrl
              dir / "build.log");
  return (checkout / "build" / "tools" / "cli" / "casrl").string();
}

void bench_train(const DdsBenchArgs& a) {
  if (a.baseline.empty() == a.commit.empty()) throw UsageError("bench train needs exactly one of --baseline or --commit");
  const fs::path dir = a.out_dir.empty() ? fs::temp_directory_path() / ("casrl-bench-train-" + std::to_string(getpid()))
                                         : fs::path(a.out_dir);
  fs::remove_all(dir);
  ensure_writable_dir(dir);
  const std::string base_exe = a.commit.empty() ? a.baseline : build_commit(a.commit, dir);
  if (!fs::exists(base_exe)) throw UsageError("baseline binary " + base_exe + " does not exist");
  const int skip = std::min<int>(3, static_cast<int>(a.updates) / 3);
  std::vector<std::string> sets;
  for (const auto& o : a.overrides) sets.insert(sets.end(), {"--set", o});
  fmt::print("casrl train --preset {} --updates {} (first {} skipped), this build vs {}; {} alternating runs each\n",
             a.preset, a.updates, skip, a.commit.empty() ? base_exe : a.commit, a.reps);
  std::map<int, std::vector<double>> rate, upd;  // 0 baseline, 1 this build
  for (int rep = 0; rep < a.reps; ++rep) {
    for (int which : {0, 1}) {
      const fs::path run = dir / fmt::format("{}-{}", which == 0 ? "base" : "this", rep);
      std::vector<std::string> targs = {which == 0 ? base_exe : self_exe(), "train", "--preset", a.preset,
                                        "--updates", std::to_string(a.updates), "--run-dir", run.string(), "--set",
                                        "eval_episodes=0"};
      targs.insert(targs.end(), sets.begin(), sets.end());
      run_checked(targs, run.string() + ".log");
      auto t = read_csv(run / "train_log.csv");
      rate[which].push_back(median({t["samples_per_s"].begin() + skip, t["samples_per_s"].end()}));
      upd[which].push_back(median({t["update_s"].begin() + skip, t["update_s"].end()}));
      fmt::print("  run {} {:<8} {:>8.0f} samples/s, update {:.3f} s\n", rep, which == 0 ? "baseline" : "this",
                 rate[which].back(), upd[which].back());
    }
  }
  const double b = median(rate[0]), t = median(rate[1]);
  fmt::print("{:<10} {:>10} {:>10}\n", "", "samples/s", "update s");
  fmt::print("{:<10} {:>10.0f} {:>10.3f}\n", "baseline", b, median(upd[0]));
  fmt::print("{:<10} {:>10.0f} {:>10.3f}\n", "this", t, median(upd[1]));
  fmt::print("ratio (this / baseline, samples/s): {:.2f}x   (runs and logs in {})\n", t / std::max(1e-9, b),
             dir.string());
}

void run_dds_bench(const std::string& what, const DdsBenchArgs& a) {
  if (what == "train") return bench_train(a);
  if (what == "fleet") return bench_fleet(a);
  if (what == "dds") return bench_dds(a);
  if (what == "dds-peer") return bench_peer(a);
  throw UsageError("unknown benchmark '" + what + "' (expected: sim, train, fleet, dds)");
}

}  // namespace casrl::cli
