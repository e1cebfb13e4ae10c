#pragma once
// Internal to common/transport: the Fast DDS entities a Participant owns (and its DDS-Security handshake
// watchdog), for the .cpp files that create their own readers and writers (dds.cpp, rpc.cpp). Not included by
// anything outside common/transport.
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/reader/ReaderDiscoveryInfo.h>
#include <fastdds/rtps/writer/WriterDiscoveryInfo.h>
#include <fastrtps/config.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/error.h"
#include "transport/dds.h"
#include "transport/handshake_tracker.h"

namespace casrl::transport {

namespace fdds = eprosima::fastdds::dds;

// ---------------------------------------------------------------------------------------------------------------
// An endpoint that the participant can re-create (watchdog recovery): open() makes a new Fast DDS entity on the
// participant's current publisher/subscriber and returns it; install() swaps it in; close() deletes one.
struct Endpoint {
  virtual ~Endpoint() = default;
  virtual void* open() = 0;
  virtual void* install(void* fresh) = 0;  // returns the previous entity
  virtual void close(void* entity, fdds::Publisher* pub, fdds::Subscriber* sub) = 0;
};

struct Participant::Impl : public fdds::DomainParticipantListener {
  using Clock = std::chrono::steady_clock;
  int domain = 0;
  std::string name;
  fdds::DomainParticipantQos qos;
  std::optional<DdsSecurity> sec;

  // Entities of the current DDS participant. `use_mu`: shared while an endpoint uses its entity, exclusive while
  // the watchdog swaps in re-created ones. `registry_mu`: the endpoint list (and the whole re-creation).
  fdds::DomainParticipant* participant = nullptr;
  fdds::Publisher* publisher = nullptr;
  fdds::Subscriber* subscriber = nullptr;
  std::shared_mutex use_mu;
  std::mutex registry_mu;
  std::vector<Endpoint*> endpoints;
  std::mutex mu;  // topics, types
  std::map<std::string, fdds::Topic*> topics;
  std::map<std::string, fdds::TypeSupport> types;

  // Watchdog state: Fast DDS's listener threads report events to `handshakes`, the watchdog thread asks it.
  std::optional<HandshakeTracker> handshakes;  // set with the expected peers before the participant exists
  // The participant a re-creation replaces: its callbacks (it may report peers removed while it is deleted) no
  // longer describe this process's connections and are ignored.
  std::atomic<const fdds::DomainParticipant*> retired{nullptr};
  std::map<std::string, int> recovered_for;  // remote GUID prefix -> re-creations made for it (watchdog thread)
  // A bound, so that a peer that can never complete a handshake with us cannot make us re-create forever.
  static constexpr int kMaxRecoveriesPerPeer = 3;
  bool may_recover = false;
  // Request/reply endpoints (rpc.cpp) hold raw Fast DDS entities that a re-creation would leave dangling: a
  // participant that has any never re-creates itself (the watchdog still reports stuck handshakes).
  std::atomic<bool> has_raw_endpoints{false};
  std::atomic<std::uint64_t> stuck{0}, recoveries{0};
  std::atomic<bool> quit{false};
  std::condition_variable_any quit_cv;
  std::thread watchdog;

  // Creating fresh DDS entities (the first time and on recovery) happens here.
  struct Entities {
    fdds::DomainParticipant* participant = nullptr;
    fdds::Publisher* publisher = nullptr;
    fdds::Subscriber* subscriber = nullptr;
  };
  Entities create_entities() {
    auto* factory = fdds::DomainParticipantFactory::get_instance();
    Entities e;
    e.participant = factory->create_participant(static_cast<fdds::DomainId_t>(domain), qos, sec ? this : nullptr,
                                                fdds::StatusMask::none());
    if (e.participant == nullptr) {
      throw Error("cannot create a DDS participant on domain " + std::to_string(domain) +
                  (sec ? " (DDS-Security refused the identity " + sec->files.cert.string() + "; see Fast DDS's log)"
                       : std::string()));
    }
    e.publisher = e.participant->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
    e.subscriber = e.participant->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
    if (e.publisher == nullptr || e.subscriber == nullptr) {
      destroy_entities(e);
      throw Error("cannot create DDS publisher/subscriber");
    }
    return e;
  }
  static void destroy_entities(Entities& e) {
    if (e.participant == nullptr) return;
    e.participant->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(e.participant);
    e.participant = nullptr;
  }

  // The topic `name` of type PubSub (registered once per participant); created once.
  template <class PubSub>
  fdds::Topic* topic_of(const std::string& topic_name_) {
    std::lock_guard<std::mutex> lock(mu);
    auto it = topics.find(topic_name_);
    if (it != topics.end()) return it->second;
    fdds::TypeSupport ts(new PubSub());
    const std::string type_name = ts.get_type_name();
    if (types.find(type_name) == types.end()) {
      if (ts.register_type(participant) != eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
        throw Error("cannot register DDS type " + type_name);
      }
      types.emplace(type_name, ts);
    }
    fdds::Topic* topic = participant->create_topic(topic_name_, type_name, fdds::TOPIC_QOS_DEFAULT);
    if (topic == nullptr) throw Error("cannot create DDS topic " + topic_name_);
    topics.emplace(topic_name_, topic);
    return topic;
  }

  // ---- listener (Fast DDS threads) ----
  static std::string prefix_of(const eprosima::fastrtps::rtps::GUID_t& g) {
    std::ostringstream ss;
    ss << g.guidPrefix;
    return ss.str();
  }
  bool tracking(const fdds::DomainParticipant* from) const { return handshakes && from != retired.load(); }
  void on_participant_discovery(fdds::DomainParticipant* from,
                                eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    using S = eprosima::fastrtps::rtps::ParticipantDiscoveryInfo;
    if (!tracking(from)) return;
    const std::string guid = prefix_of(info.info.m_guid);
    if (info.status == S::DISCOVERED_PARTICIPANT) {
      handshakes->discovered(guid, info.info.m_participantName.to_string(), Clock::now());
    } else if (info.status == S::REMOVED_PARTICIPANT || info.status == S::DROPPED_PARTICIPANT) {
      handshakes->removed(guid);
    }
  }
#if HAVE_SECURITY
  void onParticipantAuthentication(fdds::DomainParticipant* from,
                                   eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) override {
    using A = eprosima::fastrtps::rtps::ParticipantAuthenticationInfo;
    if (!tracking(from)) return;
    const std::string guid = prefix_of(info.guid);
    if (info.status == A::UNAUTHORIZED_PARTICIPANT) {
      handshakes->removed(guid);  // decided: refused is not stuck
      spdlog::debug("{}: DDS-Security refused participant {}", name, guid);
    } else {
      handshakes->authenticated(guid);
    }
  }
#endif
  void on_subscriber_discovery(fdds::DomainParticipant* from,
                               eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) override {
    if (tracking(from)) handshakes->endpoint_arrived(prefix_of(info.info.guid()));
  }
  void on_publisher_discovery(fdds::DomainParticipant* from,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    if (tracking(from)) handshakes->endpoint_arrived(prefix_of(info.info.guid()));
  }

  // ---- watchdog thread ----
  void watch() {
    std::mutex m;
    std::unique_lock<std::mutex> lk(m);
    while (!quit.load()) {
      quit_cv.wait_for(lk, std::chrono::milliseconds(250), [this] { return quit.load(); });
      if (quit.load()) return;
      const auto late = handshakes->next_overdue(Clock::now(), sec->handshake_timeout_s);
      if (!late) continue;
      ++stuck;
      const std::string problem =
          late->one_sided
              ? fmt::format("DDS-Security handshake with {} ({}) finished on this side only: none of its endpoints "
                            "arrived after {:.1f} s",
                            late->name, late->guid, late->waited_s)
              : fmt::format("DDS-Security authentication with {} ({}) not complete after {:.1f} s", late->name,
                            late->guid, late->waited_s);
      int& n = recovered_for[late->guid];
      if (!may_recover || has_raw_endpoints.load() || n >= kMaxRecoveriesPerPeer) {
        spdlog::warn("{}: handshake watchdog: {}{}", name, problem,
                     may_recover ? "; not re-creating again for it (foreign credentials?)" : "; its side recovers");
        continue;
      }
      ++n;
      ++recoveries;
      spdlog::warn("{}: handshake watchdog: {}; re-creating this participant (recovery {})", name, problem,
                   recoveries.load());
      try {
        recreate();
      } catch (const std::exception& e) {
        spdlog::error("{}: handshake watchdog: re-creating the participant failed: {}", name, e.what());
      }
    }
  }

  // New participant and endpoints first, then a short exclusive swap, then the old ones are deleted: an
  // endpoint's user (write, matched, a reader callback) never waits on Fast DDS under the lock.
  // Every peer known before is pending again from now: the new participant must discover, authenticate and get
  // endpoints from each of them, and one it never even discovers is caught too.
  void recreate() {
    const auto t0 = Clock::now();
    std::lock_guard<std::mutex> reg(registry_mu);
    retired = participant;
    handshakes->reseed(t0);
    Entities fresh;
    try {
      fresh = create_entities();
    } catch (...) {
      retired = nullptr;  // the current participant stays in use
      throw;
    }
    Entities old{participant, publisher, subscriber};
    std::map<std::string, fdds::Topic*> old_topics;
    std::vector<void*> made;
    {
      std::unique_lock<std::shared_mutex> use(use_mu);
      participant = fresh.participant;
      publisher = fresh.publisher;
      subscriber = fresh.subscriber;
      {
        std::lock_guard<std::mutex> lock(mu);
        old_topics.swap(topics);
        types.clear();
      }
      for (Endpoint* e : endpoints) made.push_back(e->open());
      for (std::size_t i = 0; i < endpoints.size(); ++i) made[i] = endpoints[i]->install(made[i]);
    }
    for (std::size_t i = 0; i < endpoints.size(); ++i) endpoints[i]->close(made[i], old.publisher, old.subscriber);
    destroy_entities(old);
    retired = nullptr;  // deleted: a later participant may get its address
    spdlog::info("{}: handshake watchdog: participant re-created in {:.2f} s (now {})", name,
                 std::chrono::duration<double>(Clock::now() - t0).count(), prefix_of(participant->guid()));
  }
};

}  // namespace casrl::transport
