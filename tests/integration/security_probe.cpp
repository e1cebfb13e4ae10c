// security_probe: a hostile (or, as a control, legitimate) DDS participant for the security tests. It joins a
// domain with whatever credentials it is given (or none), opens a writer and a reader on every casrl topic that
// its permissions let it create, publishes well-formed samples at 20 Hz for --seconds (weights with the right
// network hash, future-version trajectories, heartbeats and scenario commands of a made-up worker 77), and
// counts the samples it reads that it did not write itself. Prints one line of key=value; exit 0 when its
// participant was created, 3 when Fast DDS (or the preflight) refused it.
#include <CLI/CLI.hpp>
#include <casrl.h>
#include <fmt/format.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>

#include "config/config.h"
#include "core/error.h"
#include "core/teardown_deadline.h"
#include "rl/learner_core.h"
#include "rl/experience.h"
#include "transport/channels.h"
#include "transport/codec.h"
#include "transport/dds.h"

namespace transport = casrl::transport;
namespace wire = casrl::wire;

namespace {

constexpr std::uint64_t kMark = 0xBADBADBADULL;  // the probe's own samples carry it (a participant reads itself)

template <class W>
std::unique_ptr<W> try_make(transport::Participant& p, transport::Topic t, std::string& refused) {
  try {
    return std::make_unique<W>(p, t);
  } catch (const std::exception&) {
    refused += std::string(refused.empty() ? "" : ",") + "w:" + transport::topic_name(t);
    return nullptr;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"security_probe"};
  int domain = 0;
  double seconds = 6;
  std::string dir, identity;
  casrl::security::IdentityFiles f;
  std::string identity_ca, cert, key, permissions_ca, governance, permissions, crl;
  bool plain = false, no_preflight = false, no_crl = false;
  app.add_option("--domain", domain)->required();
  app.add_option("--seconds", seconds);
  app.add_option("--dir", dir, "credentials folder");
  app.add_option("--identity", identity, "identity in --dir");
  app.add_option("--identity-ca", identity_ca);
  app.add_option("--cert", cert);
  app.add_option("--key", key);
  app.add_option("--permissions-ca", permissions_ca);
  app.add_option("--governance", governance);
  app.add_option("--permissions", permissions);
  app.add_flag("--no-crl", no_crl);
  app.add_flag("--plain", plain, "no security at all");
  app.add_flag("--no-preflight", no_preflight, "hand the files to Fast DDS unchecked");
  std::string write_list = "weights,stats,trajectories,status,commands";
  app.add_option("--write", write_list, "topics to inject into (weights,stats,trajectories,status,commands)");
  CLI11_PARSE(app, argc, argv);

  // First, so it is destroyed last. Its participant joins the handshake watchdog, which may be re-creating it (a
  // foreign identity never authenticates), and deleting DDS entities can block inside Fast DDS 2.9
  // (eProsima/Fast-DDS#6502): bounded, so the test reads a result instead of waiting on a process that never ends.
  casrl::TeardownDeadline teardown("security_probe");

  transport::DdsOptions opt(domain);
  if (!plain) {
    transport::DdsSecurity sec;
    sec.files = casrl::security::identity_files(dir, identity);
    auto over = [](std::filesystem::path& p, const std::string& v) {
      if (!v.empty()) p = std::filesystem::absolute(v);
    };
    over(sec.files.identity_ca, identity_ca);
    over(sec.files.cert, cert);
    over(sec.files.key, key);
    over(sec.files.permissions_ca, permissions_ca);
    over(sec.files.governance, governance);
    over(sec.files.permissions, permissions);
    if (no_crl) sec.files.crl.clear();
    sec.preflight = !no_preflight;
    opt.security = sec;
  }
  std::unique_ptr<transport::Participant> p;
  try {
    p = std::make_unique<transport::Participant>(opt, "casrl-probe");
  } catch (const std::exception& e) {
    fmt::print("created=0 error=\"{}\"\n", e.what());
    return 3;
  }
  std::atomic<std::uint64_t> weights{0}, stats{0}, traj{0}, status{0}, commands{0};
  std::string refused;
  std::unique_ptr<transport::Reader<wire::PolicyWeights>> rw;
  std::unique_ptr<transport::Reader<wire::LearnerStats>> rs;
  std::unique_ptr<transport::Reader<wire::TrajectoryBatch>> rt;
  std::unique_ptr<transport::Reader<wire::WorkerStatus>> rst;
  std::unique_ptr<transport::Reader<wire::ScenarioCommand>> rc;
  auto reader = [&](auto& slot, transport::Topic t, auto cb) {
    using R = typename std::remove_reference_t<decltype(slot)>::element_type;
    try {
      slot = std::make_unique<R>(*p, t, cb);
    } catch (const std::exception&) {
      refused += std::string(refused.empty() ? "" : ",") + "r:" + transport::topic_name(t);
    }
  };
  reader(rw, transport::Topic::kWeights, [&](wire::PolicyWeights& s) { weights += s.learner_session() != kMark; });
  reader(rs, transport::Topic::kLearnerStats, [&](wire::LearnerStats& s) { stats += s.learner_session() != kMark; });
  reader(rt, transport::Topic::kTrajectories, [&](wire::TrajectoryBatch& s) { traj += s.worker_session() != kMark; });
  reader(rst, transport::Topic::kWorkerStatus, [&](wire::WorkerStatus& s) { status += s.worker_session() != kMark; });
  reader(rc, transport::Topic::kScenarioCommands,
         [&](wire::ScenarioCommand& s) { commands += s.command_id() != kMark; });

  // Well-formed samples: the tiny preset's real network shapes and hash, so only DDS-Security can stop them.
  const auto cfg = casrl::config::compose("tiny", "", {});
  casrl::rl::LearnerCore core(cfg);
  const std::uint64_t net = casrl::rl::net_hash(cfg);
  auto wants = [&](const char* t) { return ("," + write_list + ",").find(std::string(",") + t + ",") != std::string::npos; };
  auto ww = wants("weights") ? try_make<transport::Writer<wire::PolicyWeights>>(*p, transport::Topic::kWeights, refused) : nullptr;
  auto ws = wants("stats") ? try_make<transport::Writer<wire::LearnerStats>>(*p, transport::Topic::kLearnerStats, refused) : nullptr;
  auto wt = wants("trajectories") ? try_make<transport::Writer<wire::TrajectoryBatch>>(*p, transport::Topic::kTrajectories, refused) : nullptr;
  auto wst = wants("status") ? try_make<transport::Writer<wire::WorkerStatus>>(*p, transport::Topic::kWorkerStatus, refused) : nullptr;
  auto wc = wants("commands") ? try_make<transport::Writer<wire::ScenarioCommand>>(*p, transport::Topic::kScenarioCommands, refused) : nullptr;

  wire::PolicyWeights w;
  transport::encode_weights(1000000, core.actor().params(), core.critic().params(), kMark, net,
                            casrl::config::config_hash(cfg), w);
  w.samples_per_worker(transport::kUnlimitedQuota);
  wire::LearnerStats st;
  st.learner_session(kMark);
  st.state("training");
  st.update(1000000);
  st.live_workers({77});
  casrl::rl::Segment seg;
  seg.worker_id = 77;
  seg.steps.resize(11);
  for (auto& t : seg.steps) {
    t.host = {0.5f, 0.1f, 0.2f, 0.3f};
    t.n = 1;
    t.other.assign(7, 0.25f);
    t.action = 3;
    t.logp = -2.3f;
    t.policy_version = 1000000;  // a version no learner published: counted if it ever arrives
  }
  wire::TrajectoryBatch b;
  b.worker_id(77);
  b.worker_session(kMark);
  b.net_hash(net);
  b.scenario_id("injected");
  transport::append_segment(seg, b);
  wire::WorkerStatus hb;
  hb.worker_id(77);
  hb.worker_session(kMark);
  hb.state("running");
  hb.policy_version(1000000);
  wire::ScenarioCommand cmd;
  cmd.worker_id(0xFFFFFFFFU);
  cmd.command_id(kMark);
  cmd.family("circle");

  std::uint64_t written = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  std::uint64_t seq = 0;
  while (std::chrono::steady_clock::now() < end) {
    b.seq(seq++);
    if (ww) written += ww->write(w);
    if (ws) written += ws->write(st);
    if (wt) written += wt->write(b);
    if (wst) written += wst->write(hb);
    if (wc) written += wc->write(cmd);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  int matched = 0;
  for (int m : {ww ? ww->matched() : 0, ws ? ws->matched() : 0, wt ? wt->matched() : 0, wst ? wst->matched() : 0,
                wc ? wc->matched() : 0}) {
    matched += m;
  }
  // A participant matches its own readers: subtract those to count remote matches only.
  const int own = (ww && rw ? 1 : 0) + (ws && rs ? 1 : 0) + (wt && rt ? 1 : 0) + (wst && rst ? 1 : 0) + (wc && rc ? 1 : 0);
  fmt::print("created=1 read_weights={} read_stats={} read_trajectories={} read_status={} read_commands={} "
             "written={} remote_matches={} refused={}\n",
             weights.load(), stats.load(), traj.load(), status.load(), commands.load(), written, matched - own,
             refused.empty() ? "none" : refused);
  std::fflush(stdout);  // the result stands even if the teardown is cut short (std::_Exit flushes nothing)
  teardown.arm(20.0, 0);
  return 0;
}
