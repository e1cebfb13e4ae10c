// A secured fleet (DDS-Security, docs/security.md) as separate processes on this machine: `security init` +
// `fleet up --secure` trains and checkpoints; outsiders (foreign CA, no security, impostor with the right name,
// expired / not-yet-valid / revoked certificates) and a worker's own credentials used beyond its grant read
// nothing and inject nothing, counted on the receiving side (learner stats, worker heartbeats); an unsecured
// monitor sees no fleet; 1 learner + 8 workers started together always reach full match (handshake watchdog).
#include <casrl.h>
#include <catch2/catch.hpp>
#include <sys/wait.h>

#include <cstdlib>
#include <map>
#include <regex>
#include <set>

#include "../support/fleet.h"
#include "config/checkpoint.h"
#include "core/error.h"
#include "core/fs.h"
#include "security/pki.h"
#include "qos_profiles.h"

using casrl::testing::Fleet;
namespace fs = std::filesystem;
namespace transport = casrl::transport;
namespace security = casrl::security;

namespace {

// Secured tests take base+20..base+40 of CASRL_TEST_DOMAIN_BASE (the plain fleet tests use base+1..base+12).
const int kDomainBase = casrl::testing::domain_base() + 20;
const std::string kProbeExe = casrl::testing::kBin + "/tests/integration/security_probe";

// A fresh credentials folder (removed at the end of the test).
struct Creds {
  fs::path dir;
  explicit Creds(const std::string& name, int workers = 2) {
    dir = fs::temp_directory_path() / ("casrl-creds-" + name + "-" + std::to_string(::getpid()));
    fs::remove_all(dir);
    security::init_fleet(dir, transport::fleet_policy(workers), {});
  }
  ~Creds() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  std::string str() const { return dir.string(); }
  fs::path file(const std::string& id, const char* f) const { return dir / id / f; }
};

struct ProbeResult {
  int exit = -1;
  std::map<std::string, std::string> kv;
  std::string out;
  std::uint64_t n(const std::string& k) const {
    auto it = kv.find(k);
    return it == kv.end() ? 0 : std::stoull(it->second);
  }
};

ProbeResult parse_probe(const std::string& out, int status) {
  ProbeResult r;
  r.out = out;
  r.exit = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  static const std::regex kv(R"((\w+)=([^ \n"]+|"[^"]*"))");
  for (auto it = std::sregex_iterator(out.begin(), out.end(), kv); it != std::sregex_iterator(); ++it) {
    r.kv[(*it)[1]] = (*it)[2];
  }
  return r;
}

bool has_worker(const std::vector<std::uint32_t>& v, std::uint32_t id) {
  return std::find(v.begin(), v.end(), id) != v.end();
}

}  // namespace

TEST_CASE("security init refuses an existing folder and security check passes on what it made", "[security]") {
  const fs::path dir = fs::temp_directory_path() / ("casrl-creds-cli-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  Fleet f(kDomainBase + 0, "sec-cli");
  auto& init = f.start("init", {casrl::testing::kCliExe, "security", "init", dir.string(), "--workers", "3"});
  REQUIRE(init.wait(60).has_value());
  INFO(f.all_logs());
  REQUIRE(casrl::exited_ok(*init.status()));
  auto& again = f.start("init2", {casrl::testing::kCliExe, "security", "init", dir.string()});
  REQUIRE(again.wait(60).has_value());
  REQUIRE_FALSE(casrl::exited_ok(*again.status()));
  REQUIRE(f.log("init2").find("exists") != std::string::npos);
  auto& check = f.start("check", {casrl::testing::kCliExe, "security", "check", dir.string()});
  REQUIRE(check.wait(60).has_value());
  REQUIRE(casrl::exited_ok(*check.status()));
  REQUIRE(f.log("check").find("worker-3") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("security init then fleet up --secure trains to the target and checkpoints", "[security]") {
  const fs::path dir = fs::temp_directory_path() / ("casrl-creds-up-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  Fleet f(kDomainBase + 1, "sec-up");
  const std::string creds = (f.dir() / "R").string();
  auto& init = f.start("init", {casrl::testing::kCliExe, "security", "init", creds, "--workers", "2"});
  REQUIRE(init.wait(60).has_value());
  REQUIRE(casrl::exited_ok(*init.status()));
  auto& up = f.start("fleet", {casrl::testing::kCliExe, "fleet", "up", "--secure", creds, "--workers", "2",
                               "--updates", "5", "--preset", "tiny", "--domain", std::to_string(kDomainBase + 1),
                               "--run-dir", f.run_dir().string()});
  const auto st = up.wait(180);
  INFO(f.all_logs() << casrl::testing::tail(casrl::testing::slurp(f.run_dir() / "learner.log")));
  REQUIRE(st.has_value());
  REQUIRE(casrl::exited_ok(*st));
  REQUIRE(casrl::config::read_checkpoint(f.run_dir() / "checkpoint.ckpt").update() == 5);
  // The workers really acted with the learner's weights (only possible through the secured topics).
  // (5 tiny updates can be over before the second worker's handshake finishes: one worker is enough.)
  REQUIRE((casrl::testing::slurp(f.run_dir() / "worker-1.log") + casrl::testing::slurp(f.run_dir() / "worker-2.log"))
              .find("weights v0 received") != std::string::npos);
}

TEST_CASE("a secured process refuses to start when its credentials are missing or do not verify", "[security]") {
  Creds c("refuse", 2);
  Creds rogue("refuse-rogue", 2);
  Fleet f(kDomainBase + 2, "sec-refuse");
  // A worker whose id has no identity in the folder.
  auto& w9 = f.start("w9", {casrl::testing::kWorkerExe, "--id", "9", "--secure", c.str(), "--preset", "tiny",
                            "--domain", std::to_string(kDomainBase + 2)});
  REQUIRE(w9.wait(30).has_value());
  REQUIRE(WEXITSTATUS(*w9.status()) == casrl::kExitInput);
  REQUIRE(f.log("w9").find(c.str() + "/worker-9/cert.pem: missing") != std::string::npos);
  // Another fleet's permissions document in this identity's place (signed by a foreign permissions CA).
  fs::copy_file(rogue.file("worker-1", "permissions.p7s"), c.file("worker-1", "permissions.p7s"),
                fs::copy_options::overwrite_existing);
  auto& w1 = f.start("w1", {casrl::testing::kWorkerExe, "--id", "1", "--secure", c.str(), "--preset", "tiny",
                            "--domain", std::to_string(kDomainBase + 2)});
  REQUIRE(w1.wait(30).has_value());
  INFO(f.all_logs());
  REQUIRE(WEXITSTATUS(*w1.status()) == casrl::kExitInput);
  REQUIRE(f.log("w1").find("worker-1/permissions.p7s: signature does not verify") != std::string::npos);
  // security check names the same file.
  auto& chk = f.start("check", {casrl::testing::kCliExe, "security", "check", c.str()});
  REQUIRE(chk.wait(30).has_value());
  REQUIRE_FALSE(casrl::exited_ok(*chk.status()));
  REQUIRE(f.log("check").find("worker-1/permissions.p7s") != std::string::npos);
}

TEST_CASE("outsiders and a worker's credentials beyond its grant read nothing and inject nothing", "[security]") {
  const int domain = kDomainBase + 3;
  Creds c("attack", 2);
  Creds rogue("attack-rogue", 2);
  const std::string dom = std::to_string(domain);
  // Revoked before the fleet starts (CRLs are read at start-up): worker-2. Expired and future identities.
  security::revoke_identity(c.dir, "worker-2");
  security::IssueOptions expired;
  expired.not_before = 1704067200;  // 2024-01-01
  expired.days = 365;
  security::add_identity(c.dir, transport::fleet_grant("worker-5"), expired);
  security::IssueOptions future;
  future.not_before = 1893456000;  // 2030-01-01
  future.days = 365;
  security::add_identity(c.dir, transport::fleet_grant("worker-6"), future);
  // A forged grant: worker-1's name, publishing weights and commands, signed by a foreign permissions CA.
  security::Grant forged = transport::fleet_grant("learner");
  forged.name = "worker-1";
  forged.publish.push_back(transport::topic_name(transport::Topic::kScenarioCommands));
  forged.subscribe.push_back(transport::topic_name(transport::Topic::kWeights));
  security::add_identity(rogue.dir, forged, {}, true);

  Fleet f(domain, "sec-attack", {}, c.str());
  f.start_learner();
  f.start_worker(1);
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::update(s) >= 3 && Fleet::version(s, 1) >= 2; }, 90));

  // The revoked worker's own process refuses to start (its preflight checks the CRL).
  auto& w2 = f.start_worker(2);
  REQUIRE(w2.wait(30).has_value());
  REQUIRE(f.log("worker-2").find("certificate revoked") != std::string::npos);

  auto probe = [&](const std::string& key, std::vector<std::string> args,
                   const char* seconds = "8") -> casrl::Subprocess& {
    std::vector<std::string> a = {kProbeExe, "--domain", dom, "--seconds", seconds};
    a.insert(a.end(), args.begin(), args.end());
    return f.start(key, a);
  };
  const std::string R = c.str(), X = rogue.str();
  // b1: a whole foreign fleet's credentials (its own CAs, governance, permissions allowing its role).
  probe("foreign", {"--dir", X, "--identity", "learner"});
  // c: no security at all.
  probe("plain", {"--plain"});
  // b3: impostor: CN=worker-1 from the foreign CA (trusted by itself), with worker-1's stolen permissions.
  probe("impostor", {"--dir", R, "--identity", "worker-1", "--cert", rogue.file("worker-1", "cert.pem").string(),
                     "--key", rogue.file("worker-1", "key.pem").string(), "--identity-ca",
                     (rogue.dir / "ca" / "identity_ca.pem").string(), "--no-crl", "--no-preflight"});
  // b2: the same impostor with the fleet's identity CA: refused locally.
  probe("impostor-fleet-ca", {"--dir", R, "--identity", "worker-1", "--cert",
                              rogue.file("worker-1", "cert.pem").string(), "--key",
                              rogue.file("worker-1", "key.pem").string(), "--no-preflight"});
  // e1/e2: certificates not valid now, handed to Fast DDS unchecked.
  probe("expired", {"--dir", R, "--identity", "worker-5", "--no-preflight"});
  probe("future", {"--dir", R, "--identity", "worker-6", "--no-preflight"});
  // d1: worker-1's real credentials, trying every topic (its grant allows only trajectories + status out).
  probe("worker-creds", {"--dir", R, "--identity", "worker-1", "--write", "weights,stats,commands"});
  // d2: worker-1's real identity with a forged grant from a foreign permissions CA.
  probe("forged-grant", {"--dir", R, "--identity", "worker-1", "--permissions",
                         rogue.file("worker-1", "permissions.p7s").string(), "--permissions-ca",
                         (rogue.dir / "ca" / "permissions_ca.pem").string(), "--governance",
                         (rogue.dir / "governance.p7s").string(), "--no-preflight"});
  // P7: the revoked worker-2 without the CRL itself: the learner and worker-1 loaded it.
  probe("revoked", {"--dir", R, "--identity", "worker-2", "--no-crl", "--no-preflight"});
  // Our own preflight names the reason for the invalid certificates.
  probe("expired-preflight", {"--dir", R, "--identity", "worker-5"});

  std::map<std::string, ProbeResult> r;
  for (const char* k : {"foreign", "plain", "impostor", "impostor-fleet-ca", "expired", "future", "worker-creds",
                        "forged-grant", "revoked", "expired-preflight"}) {
    const auto st = f.proc(k).wait(60);
    INFO(k << " did not end in 60 s; its log:\n" << casrl::testing::tail(f.log(k)));
    REQUIRE(st.has_value());
    r[k] = parse_probe(f.log(k), *st);
  }
  // An unsecured monitor sees no fleet and fails (started after the probes: the unsecured one is visible).
  auto& mon = f.start("monitor", {casrl::testing::kCliExe, "monitor", "--once", "--domain", dom});
  REQUIRE(mon.wait(30).has_value());
  INFO(f.all_logs());

  // Nobody outside its grant read a weights or stats sample (or anything else the fleet wrote). A worker's own
  // credentials may read weights (and scenario commands) by design: that is what a worker is for; and the
  // learner's stats, which list the worker sessions it declared lost (a worker re-registers when it finds its own).
  for (const auto& [k, p] : r) {
    INFO(k << ": " << p.out);
    if (k != "worker-creds") REQUIRE(p.n("read_weights") == 0);
    if (k != "worker-creds") REQUIRE(p.n("read_stats") == 0);
    REQUIRE(p.n("read_trajectories") == 0);
    REQUIRE(p.n("read_status") == 0);
    REQUIRE(p.n("read_commands") == 0);
  }
  // Which ones Fast DDS refused outright (create_participant failed), which ones ran and were ignored.
  for (const char* k : {"impostor-fleet-ca", "expired", "future", "expired-preflight"}) {
    INFO(k << ": " << r[k].out);
    REQUIRE(r[k].exit == 3);
  }
  REQUIRE(r["expired-preflight"].out.find("certificate has expired") != std::string::npos);
  for (const char* k : {"foreign", "plain", "impostor", "worker-creds", "forged-grant", "revoked"}) {
    INFO(k << ": " << r[k].out);
    REQUIRE(r[k].exit == 0);
    if (std::string(k) != "worker-creds") REQUIRE(r[k].n("written") > 0);  // it did try to inject
  }
  // (the worker's credentials: every writer it tried is refused by its own permissions, so it wrote nothing)
  REQUIRE(r["worker-creds"].n("written") == 0);
  // The worker's own credentials: DDS-Security refuses the endpoints its grant does not name.
  const std::string refused = r["worker-creds"].kv["refused"];
  // (It may read the learner's stats: the lost sessions it must see to re-register.)
  for (const char* t : {"w:casrl/weights", "w:casrl/learner_stats", "w:casrl/scenario_commands",
                        "r:casrl/trajectories", "r:casrl/worker_status"}) {
    INFO(refused);
    REQUIRE(refused.find(t) != std::string::npos);
  }
  REQUIRE(refused.find("r:casrl/learner_stats") == std::string::npos);

  // Receiving side: the learner counted no injected trajectory (they carry a version it never published, so
  // any arrival would be counted as unknown-version or malformed), saw no worker 77, no second learner; worker-1
  // never took the injected weights (version 1000000) or the injected scenario command.
  const auto s = f.snapshot();
  REQUIRE(s.learner);
  REQUIRE(s.learner->dropped_unknown_version() == 0);
  REQUIRE(s.learner->dropped_malformed() == 0);
  REQUIRE(s.learner->dropped_wrong_net() == 0);
  REQUIRE_FALSE(has_worker(s.learner->live_workers(), 77));
  REQUIRE(s.workers.count(77) == 0);  // the test's own (monitor) participant saw no forged heartbeat
  REQUIRE(s.workers.count(1) == 1);
  REQUIRE(s.workers.at(1).status.policy_version() < 1000000);
  REQUIRE(s.workers.at(1).status.last_command_id() == 0);
  REQUIRE(f.log("learner").find("another learner") == std::string::npos);
  REQUIRE(f.proc("learner").running());

  // The unsecured monitor: no fleet, non-zero exit.
  REQUIRE_FALSE(casrl::exited_ok(*mon.status()));
  REQUIRE(f.log("monitor").find("no fleet seen") != std::string::npos);

  // Control: with a grant that allows it (a new worker identity), the same probe's trajectories do reach the
  // learner and are counted there - so the zeros above are DDS-Security's doing, not the probe's.
  security::add_identity(c.dir, transport::fleet_grant("worker-7"), {});
  // (15 s: long enough for a handshake the watchdog had to restart)
  auto& ok = probe("control", {"--dir", R, "--identity", "worker-7", "--no-crl"}, "15");
  REQUIRE(ok.wait(60).has_value());
  const bool counted = f.wait_for([](const auto& s2) { return s2.learner && s2.learner->dropped_unknown_version() > 0; }, 20);
  INFO(f.log("control"));
  REQUIRE(counted);
  REQUIRE(parse_probe(f.log("control"), *ok.status()).n("read_weights") > 0);
}

// Fast DDS 2.9 leaves about 4 % of participant pairs unauthenticated forever when 9 secured participants start
// together (dds-security-notes 5c). The handshake watchdog must turn every start into a full match. CI runs
// CASRL_SECURE_START_RUNS (default 3) starts; docs/security.md reports a 20-run session. Under TSan the tsan test
// preset raises the watchdog's bound (CASRL_HANDSHAKE_TIMEOUT_S): slow handshakes are not stuck ones.
TEST_CASE("1 learner and 8 secured workers started together always reach full match", "[security]") {
  // Under TSan, 10 starved processes on 2 cores miss 3 s leases, and a lease that expires during a handshake can
  // deadlock Fast DDS 2.9.1 itself (eProsima/Fast-DDS#6502, docs/tsan-fullmatch-deadlock-2026-12-18.txt). This
  // test is about handshakes, not leases: a slowed build gets the same profiles with a 10x lease, in this process
  // (before its first participant) and in every process it starts.
  struct TempFile {  // also unsets the variable: later test cases in this process must not inherit a deleted file
    fs::path path;
    ~TempFile() {
      if (casrl::testing::kSlowdown > 1) ::unsetenv("CASRL_QOS_FILE");
      std::error_code ec;
      fs::remove(path, ec);
    }
  } qos_file{fs::temp_directory_path() / ("casrl-fullmatch-qos-" + std::to_string(::getpid()) + ".xml")};
  if (casrl::testing::kSlowdown > 1) {
    const std::string lease = "<leaseDuration><sec>3</sec>";
    std::string xml = casrl::wire::kQosProfilesXml;
    REQUIRE(xml.find(lease) != std::string::npos);
    for (std::size_t at; (at = xml.find(lease)) != std::string::npos;) {
      xml.replace(at, lease.size(), "<leaseDuration><sec>" + std::to_string(3 * casrl::testing::kSlowdown) + "</sec>");
    }
    casrl::write_file_atomic(qos_file.path, xml);
    ::setenv("CASRL_QOS_FILE", qos_file.path.c_str(), 1);
  }
  const char* env = std::getenv("CASRL_SECURE_START_RUNS");
  const int runs = env != nullptr ? std::max(1, std::atoi(env)) : 3;
  Creds c("start", 8);
  int recovered_runs = 0, recoveries_total = 0;
  double slowest_s = 0;
  for (int run = 1; run <= runs; ++run) {
    Fleet f(kDomainBase + 4, "sec-start", {}, c.str());
    const auto t0 = std::chrono::steady_clock::now();
    f.start_learner();
    for (int i = 1; i <= 8; ++i) f.start_worker(i);
    const bool full = f.wait_for(
        [](const auto& s) {
          if (!s.learner || s.learner->matched_workers() < 8) return false;
          int with_weights = 0;
          for (const auto& [id, w] : s.workers) with_weights += w.status.policy_version() >= 0 ? 1 : 0;
          return with_weights >= 8;
        },
        90 * casrl::testing::kSlowdown);
    const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // Every watchdog action is logged by the process that acted ("re-creating this participant").
    int recoveries = static_cast<int>(f.participant().recoveries());
    const std::string logs = f.all_logs();
    for (std::size_t pos = 0; (pos = logs.find("re-creating this participant", pos)) != std::string::npos; ++pos) {
      ++recoveries;
    }
    const int stuck_seen = [&] {
      int n = 0;
      for (std::size_t pos = 0; (pos = logs.find("handshake watchdog", pos)) != std::string::npos; ++pos) ++n;
      return n;
    }();
    INFO("run " << run << ": " << logs);
    if (!full) {
      // What was missing, and what every watchdog did, compactly (the logs above are tails).
      const auto s = f.snapshot();
      std::string missing;
      for (int i = 1; i <= 8; ++i) {
        const auto it = s.workers.find(static_cast<std::uint32_t>(i));
        if (it == s.workers.end()) {
          missing += " worker-" + std::to_string(i) + " (no status)";
        } else if (it->second.status.policy_version() < 0) {
          missing += " worker-" + std::to_string(i) + " (no weights)";
        }
      }
      FAIL_CHECK("run " << run << ": learner matched " << (s.learner ? s.learner->matched_workers() : 0)
                        << " trajectory writers; missing:" << missing << "\nwatchdog lines:\n"
                        << f.lines_with("handshake watchdog"));
    }
    REQUIRE(full);
    recoveries_total += recoveries;
    recovered_runs += recoveries > 0 ? 1 : 0;
    slowest_s = std::max(slowest_s, took_s);
    WARN("secured 1+8 start, run " << run << "/" << runs << ": full match in " << took_s << " s; watchdog "
                                   << recoveries << " re-creation(s), " << stuck_seen << " report(s)\n"
                                   << f.lines_with("handshake watchdog"));
  }
  WARN("secured 1+8 start: " << runs << "/" << runs << " runs reached full match (slowest " << slowest_s
                             << " s); the watchdog acted in " << recovered_runs << " run(s), " << recoveries_total
                             << " re-creation(s) in all");
}
