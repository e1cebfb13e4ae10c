#include "transport/dds.h"

#include <casrl.h>
#include <casrlPubSubTypes.h>
#include <qos_profiles.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <spdlog/spdlog.h>

#include <fastdds/dds/log/Log.hpp>
#include <fastrtps/config.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <regex>
#include <shared_mutex>
#include <sstream>
#include <thread>
#include <utility>

#include "core/error.h"
#include "security/pki.h"
#include "transport/dds_impl.h"

namespace casrl::transport {

namespace fdds = eprosima::fastdds::dds;
using eprosima::fastrtps::types::ReturnCode_t;

namespace {

struct TopicInfo {
  const char* name;
  const char* writer_profile;
  const char* reader_profile;
};

TopicInfo info(Topic t) {
  switch (t) {
    case Topic::kTrajectories:
      return {"casrl/trajectories", "casrl_trajectories_writer", "casrl_trajectories_reader"};
    case Topic::kWeights:
      return {"casrl/weights", "casrl_weights_writer", "casrl_weights_reader"};
    case Topic::kLearnerStats:
      return {"casrl/learner_stats", "casrl_stats_writer", "casrl_stats_reader"};
    case Topic::kWorkerStatus:
      return {"casrl/worker_status", "casrl_stats_writer", "casrl_stats_reader"};
    case Topic::kScenarioCommands:
      return {"casrl/scenario_commands", "casrl_commands_writer", "casrl_commands_reader"};
    case Topic::kPolicyServerStats:
      return {"casrl/policy_server_stats", "casrl_stats_writer", "casrl_stats_reader"};
  }
  throw Error("unknown topic");
}

// Which generated TopicDataType goes with which wire type, and which topic carries it.
template <class T>
struct WireType;
template <>
struct WireType<wire::TrajectoryBatch> {
  using PubSub = wire::TrajectoryBatchPubSubType;
  static constexpr Topic topic = Topic::kTrajectories;
};
template <>
struct WireType<wire::PolicyWeights> {
  using PubSub = wire::PolicyWeightsPubSubType;
  static constexpr Topic topic = Topic::kWeights;
};
template <>
struct WireType<wire::LearnerStats> {
  using PubSub = wire::LearnerStatsPubSubType;
  static constexpr Topic topic = Topic::kLearnerStats;
};
template <>
struct WireType<wire::WorkerStatus> {
  using PubSub = wire::WorkerStatusPubSubType;
  static constexpr Topic topic = Topic::kWorkerStatus;
};
template <>
struct WireType<wire::ScenarioCommand> {
  using PubSub = wire::ScenarioCommandPubSubType;
  static constexpr Topic topic = Topic::kScenarioCommands;
};
template <>
struct WireType<wire::PolicyServerStats> {
  using PubSub = wire::PolicyServerStatsPubSubType;
  static constexpr Topic topic = Topic::kPolicyServerStats;
};

}  // namespace

const char* topic_name(Topic t) { return info(t).name; }

int resolve_domain(int flag_value) {
  int d = flag_value;
  if (d < 0) {
    const char* env = std::getenv("CASRL_DOMAIN");
    d = 0;
    if (env != nullptr && *env != '\0') {
      char* end = nullptr;
      const long v = std::strtol(env, &end, 10);
      if (end == env || *end != '\0') throw UsageError(std::string("CASRL_DOMAIN = '") + env + "' is not an integer");
      d = static_cast<int>(v);
    }
  }
  if (d < 0 || d > 232) throw UsageError("DDS domain " + std::to_string(d) + " is out of range [0, 232]");
  return d;
}

double default_handshake_timeout_s() {
  const char* env = std::getenv("CASRL_HANDSHAKE_TIMEOUT_S");
  if (env == nullptr || *env == '\0') return 5.0;
  char* end = nullptr;
  const double v = std::strtod(env, &end);
  if (end == env || *end != '\0' || !(v >= 0.5 && v <= 600.0)) {
    throw UsageError(std::string("CASRL_HANDSHAKE_TIMEOUT_S = '") + env + "' is not a number of seconds in [0.5, 600]");
  }
  return v;
}

void load_qos_profiles() {
  static std::once_flag once;
  static std::string error;
  std::call_once(once, [] {
    auto* factory = fdds::DomainParticipantFactory::get_instance();
    // Fast DDS's own default files first ($FASTRTPS_DEFAULT_PROFILES_FILE), then ours.
    factory->load_profiles();
    const char* file = std::getenv("CASRL_QOS_FILE");
    if (file != nullptr && *file != '\0') {
      if (factory->load_XML_profiles_file(file) != ReturnCode_t::RETCODE_OK) {
        error = std::string("CASRL_QOS_FILE ") + file + ": Fast DDS could not load the QoS profiles (see its log)";
      }
    } else {
      const std::string xml = wire::kQosProfilesXml;
      if (factory->load_XML_profiles_string(xml.c_str(), xml.size()) != ReturnCode_t::RETCODE_OK) {
        error = "the embedded QoS profiles (idl/casrl_qos.xml) do not load";
      }
    }
  });
  if (!error.empty()) throw InputError(error);
}

bool wait_until(const std::function<bool()>& pred, double timeout_s, const std::atomic<bool>* stop) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (true) {
    if (pred()) return true;
    if (stop != nullptr && stop->load()) return false;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Security: the process default, the fleet's grants, and the participant properties of the builtin plugins.
namespace {

std::mutex g_security_mu;
std::optional<DdsSecurity> g_process_security;

std::string file_uri(const std::filesystem::path& p) { return "file://" + std::filesystem::absolute(p).string(); }

void add_security_properties(fdds::DomainParticipantQos& qos, const security::IdentityFiles& f) {
  using eprosima::fastrtps::rtps::Property;
  auto& props = qos.properties().properties();
  auto set = [&](const std::string& k, const std::string& v) { props.emplace_back(Property(k, v)); };
  set("dds.sec.auth.plugin", "builtin.PKI-DH");
  set("dds.sec.auth.builtin.PKI-DH.identity_ca", file_uri(f.identity_ca));
  set("dds.sec.auth.builtin.PKI-DH.identity_certificate", file_uri(f.cert));
  set("dds.sec.auth.builtin.PKI-DH.private_key", file_uri(f.key));
  if (!f.crl.empty()) set("dds.sec.auth.builtin.PKI-DH.identity_crl", file_uri(f.crl));
  set("dds.sec.access.plugin", "builtin.Access-Permissions");
  set("dds.sec.access.builtin.Access-Permissions.permissions_ca", file_uri(f.permissions_ca));
  set("dds.sec.access.builtin.Access-Permissions.governance", file_uri(f.governance));
  set("dds.sec.access.builtin.Access-Permissions.permissions", file_uri(f.permissions));
  set("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

// Certificate reasons are logged by Fast DDS at Warning only; the per-handshake noise is filtered out.
void enable_security_log() {
  static std::once_flag once;
  std::call_once(once, [] {
    eprosima::fastdds::dds::Log::SetVerbosity(eprosima::fastdds::dds::Log::Kind::Warning);
    eprosima::fastdds::dds::Log::SetErrorStringFilter(
        std::regex("^(?!.*(No key material yet|Buffer is being invalidated|segment_size may be insufficient)).*"));
  });
}

std::string join(const std::vector<std::string>& v, const std::string& sep) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : sep) + s;
  return out;
}

}  // namespace

void set_process_security(const std::string& dir, const std::string& identity) {
  DdsSecurity sec;
  sec.files = security::identity_files(dir, identity);
  const auto problems = security::check_identity(sec.files);
  if (!problems.empty()) {
    throw InputError("--secure " + dir + ": identity '" + identity + "' would not start:\n  " + join(problems, "\n  "));
  }
  std::lock_guard<std::mutex> lock(g_security_mu);
  g_process_security = sec;
}

bool process_secured() {
  std::lock_guard<std::mutex> lock(g_security_mu);
  return g_process_security.has_value();
}

security::FleetPolicy fleet_policy(int workers, int robots) {
  security::FleetPolicy p;
  // rt/*: the ROS 2-style robot topics (rt/robotK/odom, rt/robotK/cmd_vel) of `casrl robots`.
  p.protected_topics = {"casrl/*", "rq/casrl/*", "rr/casrl/*", "rt/*"};
  for (const char* n : {"learner", "monitor", "policy-server", "scenario-cli", "robots-world", "ckpt-client"}) {
    p.grants.push_back(fleet_grant(n));
  }
  for (int i = 1; i <= workers; ++i) p.grants.push_back(fleet_grant("worker-" + std::to_string(i)));
  for (int k = 0; k < robots; ++k) p.grants.push_back(fleet_grant("robot-" + std::to_string(k)));
  return p;
}

security::Grant fleet_grant(const std::string& identity) {
  const std::string traj = topic_name(Topic::kTrajectories), weights = topic_name(Topic::kWeights),
                    stats = topic_name(Topic::kLearnerStats), status = topic_name(Topic::kWorkerStatus),
                    commands = topic_name(Topic::kScenarioCommands),
                    server_stats = topic_name(Topic::kPolicyServerStats);
  const std::string act_rq = "rq/casrl/actRequest", act_rr = "rr/casrl/actReply";
  const std::string ckpt_rq = "rq/casrl/checkpointRequest", ckpt_rr = "rr/casrl/checkpointReply";
  // "worker-N" / "robot-N": the prefix, then only digits.
  auto numbered = [&](const std::string& prefix) {
    return identity.rfind(prefix, 0) == 0 && identity.size() > prefix.size() &&
           identity.find_first_not_of("0123456789", prefix.size()) == std::string::npos;
  };
  security::Grant g;
  g.name = identity;
  if (identity == "learner") {
    // rq/rr casrl/checkpoint: it serves `casrl ckpt pull` (transport/checkpoint_service.h).
    g.publish = {weights, stats, "rr/casrl/checkpointReply"};
    g.subscribe = {traj, status, stats, "rq/casrl/checkpointRequest"};  // stats: a second learner on its domain
  } else if (numbered("worker-")) {
    g.publish = {traj, status};
    g.subscribe = {weights, commands, stats};  // stats: the sessions the learner declared lost
  } else if (identity == "monitor") {
    g.subscribe = {stats, status, server_stats};  // a FleetObserver also shows policy servers
  } else if (identity == "scenario-cli") {
    g.publish = {commands};
    g.subscribe = {stats, status, server_stats};
  } else if (identity == "policy-server") {
    // Only the act service: it must not answer checkpoint requests in the learner's place.
    g.publish = {act_rr, server_stats};
    g.subscribe = {weights, act_rq};  // weights: --follow
  } else if (numbered("robot-")) {
    // Robot K (casrl robots --role robot --id K): asks for actions, reads every robot's odometry (its
    // neighbours' states), commands only itself.
    const std::string k = identity.substr(6);
    g.publish = {act_rq, "rt/robot" + k + "/cmd_vel"};
    g.subscribe = {act_rr, "rt/robot*/odom"};
  } else if (identity == "robots-world") {
    // The simulated world of `casrl robots`: publishes odometry, reads the robots' commands.
    g.publish = {"rt/robot*/odom"};
    g.subscribe = {"rt/robot*/cmd_vel"};
  } else if (identity == "ckpt-client") {
    g.publish = {ckpt_rq};  // `casrl ckpt pull`
    g.subscribe = {ckpt_rr};
  } else {
    throw UsageError("identity '" + identity +
                     "': expected learner, worker-N, monitor, policy-server, scenario-cli, robot-N, robots-world or "
                     "ckpt-client");
  }
  return g;
}

Participant::Participant(const DdsOptions& opt, const std::string& name) : impl_(std::make_unique<Impl>()) {
  load_qos_profiles();
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  Impl& m = *impl_;
  const char* env = std::getenv("CASRL_DDS_PARTICIPANT");
  const std::string profile = env != nullptr && *env != '\0' ? env : "casrl_participant";
  if (factory->get_participant_qos_from_profile(profile, m.qos) != ReturnCode_t::RETCODE_OK) {
    throw InputError("QoS profiles have no participant profile '" + profile + "' (CASRL_DDS_PARTICIPANT)");
  }
  m.qos.name(name);
  m.name = name;
  m.domain = opt.domain_id;
  if (opt.security) {
    m.sec = opt.security;
  } else {
    std::lock_guard<std::mutex> lock(g_security_mu);
    m.sec = g_process_security;
  }
  if (m.sec) {
    if (m.sec->preflight) {
      const auto problems = security::check_identity(m.sec->files, m.domain);
      if (!problems.empty()) {
        throw InputError("DDS-Security: " + m.sec->files.cert.string() + " would not start:\n  " +
                         join(problems, "\n  "));
      }
    }
    enable_security_log();
    add_security_properties(m.qos, m.sec->files);
    // Who this participant waits for (fleet names: casrl-learner, casrl-worker-N; see the class comment).
    if (name == "casrl-learner") {
      m.handshakes.emplace(std::vector<std::string>{"casrl-worker-"});
    } else if (name.rfind("casrl-worker-", 0) == 0) {
      m.handshakes.emplace(std::vector<std::string>{"casrl-learner"});
      m.may_recover = true;
    } else {
      // Observers (monitor, tests) also show policy servers.
      m.handshakes.emplace(std::vector<std::string>{"casrl-learner", "casrl-worker-", "casrl-policy-server"});
      m.may_recover = true;
    }
  }
  Impl::Entities e = m.create_entities();
  m.participant = e.participant;
  m.publisher = e.publisher;
  m.subscriber = e.subscriber;
  if (m.sec) m.watchdog = std::thread([&m] { m.watch(); });
}

Participant::~Participant() {
  Impl& m = *impl_;
  if (m.watchdog.joinable()) {
    m.quit = true;
    m.quit_cv.notify_all();
    m.watchdog.join();
  }
  Impl::Entities e{m.participant, m.publisher, m.subscriber};
  Impl::destroy_entities(e);
}

bool Participant::secured() const { return impl_->sec.has_value(); }
int Participant::domain() const { return impl_->domain; }
std::uint64_t Participant::handshakes_stuck() const { return impl_->stuck.load(); }
std::uint64_t Participant::recoveries() const { return impl_->recoveries.load(); }

// ---------------------------------------------------------------------------------------------------------------
// Matched counts come from the entities' matched callbacks, kept per entity under a leaf mutex (nothing else is
// locked under it), not from get_publication/subscription_matched_status: Fast DDS 2.9 updates that status on its
// discovery thread without the entity mutex the getter reads it under (a data race ThreadSanitizer reports when a
// remote participant's lease expires); the callback runs on that same thread, right after the update.
class MatchedCounts {
 public:
  void set(const void* entity, int n) {
    std::lock_guard<std::mutex> lock(mu_);
    counts_[entity] = n;
  }
  int get(const void* entity) const {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = counts_.find(entity);
    return it == counts_.end() ? 0 : it->second;
  }
  void forget(const void* entity) {
    std::lock_guard<std::mutex> lock(mu_);
    counts_.erase(entity);
  }

 private:
  mutable std::mutex mu_;
  std::map<const void*, int> counts_;  // a participant re-created by the watchdog briefly has two entities
};

template <class T>
struct Writer<T>::Impl : public fdds::DataWriterListener, public Endpoint {
  Participant::Impl* p = nullptr;
  Topic topic{};
  fdds::DataWriter* writer = nullptr;
  MatchedCounts matched;

  void on_publication_matched(fdds::DataWriter* w, const fdds::PublicationMatchedStatus& st) override {
    matched.set(w, st.current_count);
  }
  void* open() override {
    fdds::Topic* t = p->template topic_of<typename WireType<T>::PubSub>(info(topic).name);
    fdds::DataWriter* w = p->publisher->create_datawriter_with_profile(t, info(topic).writer_profile, this);
    if (w == nullptr) {
      throw Error(std::string("cannot create a DataWriter for ") + topic_name(topic) + " with profile " +
                  info(topic).writer_profile + (p->sec ? " (not granted by this identity's DDS-Security permissions?)" : ""));
    }
    return w;
  }
  void* install(void* fresh) override { return std::exchange(writer, static_cast<fdds::DataWriter*>(fresh)); }
  void close(void* e, fdds::Publisher* pub, fdds::Subscriber*) override {
    if (e == nullptr) return;
    auto* w = static_cast<fdds::DataWriter*>(e);
    w->set_listener(nullptr);
    pub->delete_datawriter(w);
    matched.forget(w);
  }
};

template <class T>
Writer<T>::Writer(Participant& p, Topic topic) : impl_(std::make_unique<Impl>()) {
  if (topic != WireType<T>::topic) throw Error(std::string("wrong sample type for topic ") + topic_name(topic));
  impl_->p = &p.impl();
  impl_->topic = topic;
  std::lock_guard<std::mutex> reg(impl_->p->registry_mu);
  impl_->writer = static_cast<fdds::DataWriter*>(impl_->open());
  impl_->p->endpoints.push_back(impl_.get());
}

template <class T>
Writer<T>::~Writer() {
  std::lock_guard<std::mutex> reg(impl_->p->registry_mu);
  auto& eps = impl_->p->endpoints;
  eps.erase(std::remove(eps.begin(), eps.end(), impl_.get()), eps.end());
  impl_->close(impl_->writer, impl_->p->publisher, impl_->p->subscriber);
}

template <class T>
bool Writer<T>::write(T& sample) {
  std::shared_lock<std::shared_mutex> use(impl_->p->use_mu);
  return impl_->writer->write(&sample);
}

template <class T>
int Writer<T>::matched() const {
  std::shared_lock<std::shared_mutex> use(impl_->p->use_mu);
  return impl_->matched.get(impl_->writer);
}

template <class T>
bool Writer<T>::wait_acked(double timeout_s) {
  std::shared_lock<std::shared_mutex> use(impl_->p->use_mu);
  return impl_->writer->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(static_cast<long double>(timeout_s))) ==
         ReturnCode_t::RETCODE_OK;
}

// ---------------------------------------------------------------------------------------------------------------
template <class T>
struct Reader<T>::Impl : public fdds::DataReaderListener, public Endpoint {
  Participant::Impl* p = nullptr;
  Topic topic{};
  fdds::DataReader* reader = nullptr;
  Callback cb;
  std::mutex take_mu;  // one callback at a time (two readers exist for a moment during a recovery)
  T sample;  // reused: large sequences keep their capacity between samples
  MatchedCounts matched;

  void on_subscription_matched(fdds::DataReader* r, const fdds::SubscriptionMatchedStatus& st) override {
    matched.set(r, st.current_count);
  }

  void on_data_available(fdds::DataReader* r) override {
    std::lock_guard<std::mutex> lock(take_mu);
    fdds::SampleInfo si;
    while (r->take_next_sample(&sample, &si) == ReturnCode_t::RETCODE_OK) {
      if (!si.valid_data) continue;
      try {
        cb(sample);
      } catch (const std::exception& e) {
        spdlog::error("{}: sample handler failed: {}", r->get_topicdescription()->get_name(), e.what());
      }
    }
  }
  void* open() override {
    fdds::Topic* t = p->template topic_of<typename WireType<T>::PubSub>(info(topic).name);
    fdds::DataReader* r = p->subscriber->create_datareader_with_profile(t, info(topic).reader_profile, this);
    if (r == nullptr) {
      throw Error(std::string("cannot create a DataReader for ") + topic_name(topic) + " with profile " +
                  info(topic).reader_profile + (p->sec ? " (not granted by this identity's DDS-Security permissions?)" : ""));
    }
    return r;
  }
  void* install(void* fresh) override { return std::exchange(reader, static_cast<fdds::DataReader*>(fresh)); }
  void close(void* e, fdds::Publisher*, fdds::Subscriber* sub) override {
    if (e == nullptr) return;
    auto* r = static_cast<fdds::DataReader*>(e);
    r->set_listener(nullptr);
    sub->delete_datareader(r);
    matched.forget(r);
  }
};

template <class T>
Reader<T>::Reader(Participant& p, Topic topic, Callback on_sample) : impl_(std::make_unique<Impl>()) {
  if (topic != WireType<T>::topic) throw Error(std::string("wrong sample type for topic ") + topic_name(topic));
  impl_->p = &p.impl();
  impl_->topic = topic;
  {
    // Published under the callback's own mutex: what this thread built before (the callback's state, the reused
    // sample) happens-before the first callback on Fast DDS's thread, also for ThreadSanitizer, which cannot see
    // the synchronisation inside the uninstrumented Fast DDS.
    std::lock_guard<std::mutex> lock(impl_->take_mu);
    impl_->cb = std::move(on_sample);
  }
  std::lock_guard<std::mutex> reg(impl_->p->registry_mu);
  impl_->reader = static_cast<fdds::DataReader*>(impl_->open());
  impl_->p->endpoints.push_back(impl_.get());
}

template <class T>
Reader<T>::~Reader() {
  std::lock_guard<std::mutex> reg(impl_->p->registry_mu);
  auto& eps = impl_->p->endpoints;
  eps.erase(std::remove(eps.begin(), eps.end(), impl_.get()), eps.end());
  impl_->close(impl_->reader, impl_->p->publisher, impl_->p->subscriber);
}

template <class T>
int Reader<T>::matched() const {
  std::shared_lock<std::shared_mutex> use(impl_->p->use_mu);
  return impl_->matched.get(impl_->reader);
}

template class Writer<wire::TrajectoryBatch>;
template class Writer<wire::PolicyWeights>;
template class Writer<wire::LearnerStats>;
template class Writer<wire::WorkerStatus>;
template class Writer<wire::ScenarioCommand>;
template class Writer<wire::PolicyServerStats>;
template class Reader<wire::TrajectoryBatch>;
template class Reader<wire::PolicyWeights>;
template class Reader<wire::LearnerStats>;
template class Reader<wire::WorkerStatus>;
template class Reader<wire::ScenarioCommand>;
template class Reader<wire::PolicyServerStats>;

}  // namespace casrl::transport
