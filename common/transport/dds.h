#pragma once
// Thin ownership layer over Fast DDS 2.9 (DDS-layer API). A Participant owns its DomainParticipant, one
// publisher and one subscriber; Writer<T> / Reader<T> own their DataWriter / DataReader and are created from
// the QoS profiles in idl/casrl_qos.xml (loaded once, before the first entity). Fast DDS headers stay in
// dds.cpp; T is one of the generated casrl::wire types (explicitly instantiated there).
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "security/pki.h"

namespace casrl::transport {

enum class Topic { kTrajectories, kWeights, kLearnerStats, kWorkerStatus, kScenarioCommands, kPolicyServerStats };
const char* topic_name(Topic t);

// The handshake watchdog's bound: $CASRL_HANDSHAKE_TIMEOUT_S when set (slow machines, sanitizer builds), else 5 s.
// UsageError when the variable is not a number in [0.5, 600].
double default_handshake_timeout_s();

// DDS-Security for a participant (docs/security.md): the identity's files, checked before Fast DDS sees them
// (Fast DDS reports most mistakes as a silent "no match" or an unexplained failure).
struct DdsSecurity {
  security::IdentityFiles files;
  bool preflight = true;  // false only for attack tests that must reach Fast DDS with bad files
  double handshake_timeout_s = default_handshake_timeout_s();  // watchdog bound (see Participant)
};

struct DdsOptions {
  DdsOptions(int domain = 0) : domain_id(domain) {}  // NOLINT: implicit, `Participant({domain}, name)`
  DdsOptions(int domain, DdsSecurity sec) : domain_id(domain), security(std::move(sec)) {}
  int domain_id = 0;  // --domain, else $CASRL_DOMAIN, else 0
  std::optional<DdsSecurity> security;  // unset: the process default (set_process_security), else plain
};
// The domain of `--domain` when given (>= 0), else $CASRL_DOMAIN, else 0. UsageError outside [0, 232].
int resolve_domain(int flag_value);

// Secures every participant this process creates without its own DdsOptions::security (set once, in main(),
// from --secure DIR; see transport/secure_option.h). Throws InputError naming every file that would not verify.
void set_process_security(const std::string& dir, const std::string& identity);
bool process_secured();

// The fleet's access policy: which identity may publish / subscribe which casrl topic (the one list of it;
// `casrl security init` signs it into permissions documents). Workers 1..workers, robots 0..robots-1.
security::FleetPolicy fleet_policy(int workers, int robots = 4);
// The grant of one identity of that policy (learner, worker-N, monitor, policy-server, scenario-cli, robot-N,
// robots-world, ckpt-client); UsageError for other names.
security::Grant fleet_grant(const std::string& identity);
// Loads the QoS profiles (embedded, or $CASRL_QOS_FILE) once per process. Throws InputError naming the file
// when they do not parse. Called by Participant; exposed for tests.
void load_qos_profiles();

// A secured participant also runs a handshake watchdog: a peer it expects (learner <-> workers, observers -> both
// and policy servers) that is discovered but not authenticated within handshake_timeout_s is logged and counted; a worker or
// an observer then re-creates its DomainParticipant and every endpoint (a new GUID gets a new handshake; Fast DDS
// 2.9 leaves ~4 % of pairs stuck when 9 participants start together). The learner only logs: it holds the
// transient-local weights, and its workers recover for it.
class Participant {
 public:
  Participant(const DdsOptions& opt, const std::string& name);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  bool secured() const;
  int domain() const;
  std::uint64_t handshakes_stuck() const;  // expected peers that did not authenticate in time
  std::uint64_t recoveries() const;        // participant re-creations by the watchdog

  struct Impl;
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// Waits until `pred` holds, polling every 10 ms; false on timeout or when `stop` becomes true.
bool wait_until(const std::function<bool()>& pred, double timeout_s, const std::atomic<bool>* stop = nullptr);

template <class T>
class Writer {
 public:
  Writer(Participant& p, Topic topic);
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  bool write(T& sample);   // false when Fast DDS refused it (history full past max_blocking_time)
  int matched() const;     // matched readers
  // Waits for every matched reader to acknowledge what was written (reliable topics).
  bool wait_acked(double timeout_s);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

template <class T>
class Reader {
 public:
  // `on_sample` runs on a Fast DDS listener thread for every valid sample taken, with a reused sample object
  // (it may swap vectors out). It must not throw.
  using Callback = std::function<void(T&)>;
  Reader(Participant& p, Topic topic, Callback on_sample);
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  int matched() const;  // matched writers

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace casrl::transport
