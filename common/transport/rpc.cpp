#include "transport/rpc.h"

#include <casrl_ros.h>
#include <casrl_rosPubSubTypes.h>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/rtps/common/InstanceHandle.h>
#include <fastdds/rtps/common/WriteParams.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <set>

#include "core/error.h"
#include "transport/dds_impl.h"

namespace casrl::transport {

namespace fdds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using eprosima::fastrtps::types::ReturnCode_t;
using Guid = std::array<std::uint8_t, 16>;

namespace {

constexpr const char* kWriterProfile = "casrl_service_writer";
constexpr const char* kReaderProfile = "casrl_service_reader";

// Why Fast DDS may have refused an endpoint (it logs no reason for a topic outside the permissions).
std::string refusal_hint(const Participant::Impl& p) {
  return p.sec ? " (not granted by this identity's DDS-Security permissions?)" : "";
}

std::string service_name(Service s) {
  switch (s) {
    case Service::kAct: return "casrl/act";
    case Service::kCheckpoint: return "casrl/checkpoint";
  }
  throw Error("unknown service");
}

template <class T>
struct PubSubOf;
template <>
struct PubSubOf<casrl_msgs::srv::dds_::Act_Request_> {
  using type = casrl_msgs::srv::dds_::Act_Request_PubSubType;
};
template <>
struct PubSubOf<casrl_msgs::srv::dds_::Act_Response_> {
  using type = casrl_msgs::srv::dds_::Act_Response_PubSubType;
};
template <>
struct PubSubOf<casrl_msgs::srv::dds_::Checkpoint_Request_> {
  using type = casrl_msgs::srv::dds_::Checkpoint_Request_PubSubType;
};
template <>
struct PubSubOf<casrl_msgs::srv::dds_::Checkpoint_Response_> {
  using type = casrl_msgs::srv::dds_::Checkpoint_Response_PubSubType;
};

template <>
struct PubSubOf<nav_msgs::msg::dds_::Odometry_> {
  using type = nav_msgs::msg::dds_::Odometry_PubSubType;
};
template <>
struct PubSubOf<geometry_msgs::msg::dds_::Twist_> {
  using type = geometry_msgs::msg::dds_::Twist_PubSubType;
};

Guid to_bytes(const rtps::GUID_t& g) {
  Guid out{};
  std::memcpy(out.data(), g.guidPrefix.value, 12);
  std::memcpy(out.data() + 12, g.entityId.value, 4);
  return out;
}

rtps::GUID_t from_bytes(const Guid& b) {
  rtps::GUID_t g;
  std::memcpy(g.guidPrefix.value, b.data(), 12);
  std::memcpy(g.entityId.value, b.data() + 12, 4);
  return g;
}

std::int64_t seq_of(const rtps::SequenceNumber_t& s) {
  return static_cast<std::int64_t>((static_cast<std::uint64_t>(static_cast<std::uint32_t>(s.high)) << 32) | s.low);
}

rtps::SequenceNumber_t to_seq(std::int64_t v) {
  rtps::SequenceNumber_t s;
  s.high = static_cast<std::int32_t>(static_cast<std::uint64_t>(v) >> 32);
  s.low = static_cast<std::uint32_t>(static_cast<std::uint64_t>(v) & 0xFFFFFFFFULL);
  return s;
}

}  // namespace

std::string request_topic(Service s) { return "rq/" + service_name(s) + "Request"; }
std::string reply_topic(Service s) { return "rr/" + service_name(s) + "Reply"; }

// -----------------------------------------------------------------------------------------------------------------
template <class Req, class Rep>
struct ServiceServer<Req, Rep>::Impl : public fdds::DataReaderListener, public fdds::DataWriterListener {
  Participant::Impl* p = nullptr;
  fdds::DataReader* reader = nullptr;
  fdds::DataWriter* writer = nullptr;
  Handler handler;
  double hold_s = 2.0;
  Req sample;

  struct Held {
    RequestId id;
    Rep rep;
    std::chrono::steady_clock::time_point since;
  };
  mutable std::mutex mu;
  std::set<Guid> matched_readers;  // reply readers the reply writer has matched
  std::deque<Held> held;
  std::uint64_t dropped = 0;
  std::atomic<int> clients{0};

  void on_data_available(fdds::DataReader* r) override {
    fdds::SampleInfo si;
    while (r->take_next_sample(&sample, &si) == ReturnCode_t::RETCODE_OK) {
      if (!si.valid_data) continue;
      RequestId id;
      const rtps::GUID_t& reply_reader = si.related_sample_identity.writer_guid();
      id.reply_to = to_bytes(reply_reader != rtps::GUID_t::unknown() ? reply_reader : si.sample_identity.writer_guid());
      id.seq = seq_of(si.sample_identity.sequence_number());
      try {
        handler(sample, id);
      } catch (const std::exception& e) {
        spdlog::error("{}: request handler failed: {}", r->get_topicdescription()->get_name(), e.what());
      }
    }
  }
  void on_subscription_matched(fdds::DataReader*, const fdds::SubscriptionMatchedStatus& st) override {
    clients.store(st.current_count);
  }
  void on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& st) override {
    const Guid g = to_bytes(rtps::iHandle2GUID(st.last_subscription_handle));
    std::lock_guard<std::mutex> lock(mu);
    if (st.current_count_change > 0) {
      matched_readers.insert(g);
    } else if (st.current_count_change < 0) {
      matched_readers.erase(g);
    }
  }

  bool write(const RequestId& id, Rep& rep) {
    rtps::WriteParams wp;
    rtps::SampleIdentity related;
    related.writer_guid(from_bytes(id.reply_to));
    related.sequence_number(to_seq(id.seq));
    wp.related_sample_identity(related);
    return writer->write(&rep, wp);
  }
};

template <class Req, class Rep>
ServiceServer<Req, Rep>::ServiceServer(Participant& p, Service s, Handler on_request, double hold_s)
    : impl_(std::make_unique<Impl>()) {
  impl_->p = &p.impl();
  impl_->p->has_raw_endpoints = true;  // raw entities: no watchdog re-creation (dds_impl.h)
  impl_->handler = std::move(on_request);
  impl_->hold_s = hold_s;
  fdds::Topic* rq = impl_->p->template topic_of<typename PubSubOf<Req>::type>(request_topic(s));
  fdds::Topic* rr = impl_->p->template topic_of<typename PubSubOf<Rep>::type>(reply_topic(s));
  // The writer first: a request must never find no way to answer it.
  impl_->writer = impl_->p->publisher->create_datawriter_with_profile(rr, kWriterProfile, impl_.get());
  if (impl_->writer == nullptr) throw Error("cannot create a DataWriter for " + reply_topic(s) + refusal_hint(*impl_->p));
  impl_->reader = impl_->p->subscriber->create_datareader_with_profile(rq, kReaderProfile, impl_.get());
  if (impl_->reader == nullptr) {
    impl_->writer->set_listener(nullptr);
    impl_->p->publisher->delete_datawriter(impl_->writer);
    throw Error("cannot create a DataReader for " + request_topic(s) + refusal_hint(*impl_->p));
  }
}

template <class Req, class Rep>
ServiceServer<Req, Rep>::~ServiceServer() {
  if (impl_->reader != nullptr) {
    impl_->reader->set_listener(nullptr);
    impl_->p->subscriber->delete_datareader(impl_->reader);
  }
  if (impl_->writer != nullptr) {
    impl_->writer->set_listener(nullptr);
    impl_->p->publisher->delete_datawriter(impl_->writer);
  }
}

template <class Req, class Rep>
bool ServiceServer<Req, Rep>::reply(const RequestId& id, Rep& rep) {
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    if (impl_->matched_readers.count(id.reply_to) == 0) {
      impl_->held.push_back({id, rep, std::chrono::steady_clock::now()});
      return true;
    }
  }
  return impl_->write(id, rep);
}

template <class Req, class Rep>
void ServiceServer<Req, Rep>::poll() {
  std::deque<typename Impl::Held> ready;
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    if (impl_->held.empty()) return;
    const auto now = std::chrono::steady_clock::now();
    std::deque<typename Impl::Held> keep;
    for (auto& h : impl_->held) {
      if (impl_->matched_readers.count(h.id.reply_to) != 0) {
        ready.push_back(std::move(h));
      } else if (std::chrono::duration<double>(now - h.since).count() > impl_->hold_s) {
        ++impl_->dropped;
        spdlog::warn("service reply dropped: the client's reply reader did not match within {:.1f} s", impl_->hold_s);
      } else {
        keep.push_back(std::move(h));
      }
    }
    impl_->held.swap(keep);
  }
  for (auto& h : ready) impl_->write(h.id, h.rep);
}

template <class Req, class Rep>
std::uint64_t ServiceServer<Req, Rep>::replies_dropped() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->dropped;
}

template <class Req, class Rep>
std::size_t ServiceServer<Req, Rep>::held() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->held.size();
}

template <class Req, class Rep>
int ServiceServer<Req, Rep>::matched_clients() const {
  return impl_->clients.load();
}

// -----------------------------------------------------------------------------------------------------------------
template <class Req, class Rep>
struct ServiceClient<Req, Rep>::Impl : public fdds::DataReaderListener, public fdds::DataWriterListener {
  Participant::Impl* p = nullptr;
  fdds::DataReader* reader = nullptr;
  fdds::DataWriter* writer = nullptr;
  // Matched counts from the matched callbacks, not get_*_matched_status (racy in Fast DDS 2.9; see dds.cpp).
  std::atomic<int> writer_matched{0}, reader_matched{0};
  void on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& st) override {
    writer_matched.store(st.current_count);
  }
  void on_subscription_matched(fdds::DataReader*, const fdds::SubscriptionMatchedStatus& st) override {
    reader_matched.store(st.current_count);
  }
  rtps::GUID_t reader_guid, writer_guid;
  Rep sample;
  std::mutex mu;
  std::condition_variable cv;
  std::map<std::int64_t, Rep> replies;  // arrived, not yet taken by wait()
  // Sequence numbers whose reply was taken or given up on: later replies to them (a second server, a late one) are
  // ignored. The newest kClosedKept are remembered, everything older counts as closed.
  static constexpr std::size_t kClosedKept = 4096;
  std::set<std::int64_t> closed;
  std::int64_t closed_floor = 0;

  bool is_closed(std::int64_t seq) const { return seq <= closed_floor || closed.count(seq) != 0; }
  void close(std::int64_t seq) {
    closed.insert(seq);
    while (closed.size() > kClosedKept) {
      closed_floor = std::max(closed_floor, *closed.begin());
      closed.erase(closed.begin());
    }
    replies.erase(replies.begin(), replies.upper_bound(closed_floor));
  }
  std::atomic<std::uint64_t> foreign{0};

  void on_data_available(fdds::DataReader* r) override {
    fdds::SampleInfo si;
    while (r->take_next_sample(&sample, &si) == ReturnCode_t::RETCODE_OK) {
      if (!si.valid_data) continue;
      const rtps::GUID_t& to = si.related_sample_identity.writer_guid();
      if (to != reader_guid && to != writer_guid) {
        foreign.fetch_add(1);
        continue;
      }
      const std::int64_t seq = seq_of(si.related_sample_identity.sequence_number());
      std::lock_guard<std::mutex> lock(mu);
      if (is_closed(seq)) continue;  // a duplicate, or one we gave up on
      replies[seq] = sample;  // also before wait(seq) starts: a fast (same-process) server answers inside write()
      cv.notify_all();
    }
  }
};

template <class Req, class Rep>
ServiceClient<Req, Rep>::ServiceClient(Participant& p, Service s) : impl_(std::make_unique<Impl>()) {
  impl_->p = &p.impl();
  impl_->p->has_raw_endpoints = true;  // raw entities: no watchdog re-creation (dds_impl.h)
  fdds::Topic* rq = impl_->p->template topic_of<typename PubSubOf<Req>::type>(request_topic(s));
  fdds::Topic* rr = impl_->p->template topic_of<typename PubSubOf<Rep>::type>(reply_topic(s));
  impl_->reader = impl_->p->subscriber->create_datareader_with_profile(rr, kReaderProfile, impl_.get());
  if (impl_->reader == nullptr) throw Error("cannot create a DataReader for " + reply_topic(s) + refusal_hint(*impl_->p));
  impl_->writer = impl_->p->publisher->create_datawriter_with_profile(rq, kWriterProfile, impl_.get());
  if (impl_->writer == nullptr) {
    // The destructor will not run: release the reader (its listener is impl_) before unwinding.
    impl_->reader->set_listener(nullptr);
    impl_->p->subscriber->delete_datareader(impl_->reader);
    throw Error("cannot create a DataWriter for " + request_topic(s) + refusal_hint(*impl_->p));
  }
  impl_->reader_guid = impl_->reader->guid();
  impl_->writer_guid = impl_->writer->guid();
}

template <class Req, class Rep>
ServiceClient<Req, Rep>::~ServiceClient() {
  if (impl_->reader != nullptr) {
    impl_->reader->set_listener(nullptr);
    impl_->p->subscriber->delete_datareader(impl_->reader);
  }
  if (impl_->writer != nullptr) {
    impl_->writer->set_listener(nullptr);
    impl_->p->publisher->delete_datawriter(impl_->writer);
  }
}

template <class Req, class Rep>
bool ServiceClient<Req, Rep>::server_matched() const {
  return impl_->writer_matched.load() > 0 && impl_->reader_matched.load() > 0;
}

template <class Req, class Rep>
bool ServiceClient<Req, Rep>::wait_for_server(double timeout_s, const std::atomic<bool>* stop) {
  return wait_until([this] { return server_matched(); }, timeout_s, stop);
}

template <class Req, class Rep>
std::int64_t ServiceClient<Req, Rep>::send(Req& req) {
  rtps::WriteParams wp;
  rtps::SampleIdentity related;
  related.writer_guid(impl_->reader_guid);  // where the reply goes (rmw_fastrtps convention)
  wp.related_sample_identity(related);
  // No lock across the write: a server in this process replies from inside it (intra-process delivery), and the
  // listener then needs `mu`. Its early reply is kept in `replies` until wait() takes it.
  if (!impl_->writer->write(&req, wp)) return 0;
  return seq_of(wp.sample_identity().sequence_number());
}

template <class Req, class Rep>
bool ServiceClient<Req, Rep>::wait(std::int64_t seq, Rep& out, double timeout_s) {
  std::unique_lock<std::mutex> lock(impl_->mu);
  const bool got = impl_->cv.wait_for(lock, std::chrono::duration<double>(timeout_s),
                                      [&] { return impl_->replies.count(seq) != 0; });
  if (got) {
    auto it = impl_->replies.find(seq);
    out = std::move(it->second);
    impl_->replies.erase(it);
  }
  impl_->close(seq);
  return got;
}

template <class Req, class Rep>
std::uint64_t ServiceClient<Req, Rep>::foreign_replies() const {
  return impl_->foreign.load();
}

// -----------------------------------------------------------------------------------------------------------------
template <class T>
struct NamedWriter<T>::Impl : public fdds::DataWriterListener {
  Participant::Impl* p = nullptr;
  fdds::DataWriter* writer = nullptr;
  std::atomic<int> matched{0};  // from the callback, not get_publication_matched_status (see ServiceClient)
  void on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& st) override {
    matched.store(st.current_count);
  }
};

template <class T>
NamedWriter<T>::NamedWriter(Participant& p, const std::string& topic) : impl_(std::make_unique<Impl>()) {
  impl_->p = &p.impl();
  impl_->p->has_raw_endpoints = true;  // raw entities: no watchdog re-creation (dds_impl.h)
  fdds::Topic* t = impl_->p->template topic_of<typename PubSubOf<T>::type>(topic);
  impl_->writer = impl_->p->publisher->create_datawriter_with_profile(t, kWriterProfile, impl_.get());
  if (impl_->writer == nullptr) throw Error("cannot create a DataWriter for " + topic + refusal_hint(*impl_->p));
}

template <class T>
NamedWriter<T>::~NamedWriter() {
  if (impl_->writer != nullptr) {
    impl_->writer->set_listener(nullptr);
    impl_->p->publisher->delete_datawriter(impl_->writer);
  }
}

template <class T>
bool NamedWriter<T>::write(T& sample) {
  return impl_->writer->write(&sample);
}

template <class T>
int NamedWriter<T>::matched() const {
  return impl_->matched.load();
}

template <class T>
struct NamedReader<T>::Impl : public fdds::DataReaderListener {
  Participant::Impl* p = nullptr;
  fdds::DataReader* reader = nullptr;
  Callback cb;
  T sample;
  std::atomic<int> matched{0};  // from the callback, not get_subscription_matched_status (see ServiceClient)
  void on_subscription_matched(fdds::DataReader*, const fdds::SubscriptionMatchedStatus& st) override {
    matched.store(st.current_count);
  }
  void on_data_available(fdds::DataReader* r) override {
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
};

template <class T>
NamedReader<T>::NamedReader(Participant& p, const std::string& topic, Callback cb) : impl_(std::make_unique<Impl>()) {
  impl_->p = &p.impl();
  impl_->p->has_raw_endpoints = true;  // raw entities: no watchdog re-creation (dds_impl.h)
  impl_->cb = std::move(cb);
  fdds::Topic* t = impl_->p->template topic_of<typename PubSubOf<T>::type>(topic);
  impl_->reader = impl_->p->subscriber->create_datareader_with_profile(t, kReaderProfile, impl_.get());
  if (impl_->reader == nullptr) throw Error("cannot create a DataReader for " + topic + refusal_hint(*impl_->p));
}

template <class T>
NamedReader<T>::~NamedReader() {
  if (impl_->reader != nullptr) {
    impl_->reader->set_listener(nullptr);
    impl_->p->subscriber->delete_datareader(impl_->reader);
  }
}

template <class T>
int NamedReader<T>::matched() const {
  return impl_->matched.load();
}

template class NamedWriter<nav_msgs::msg::dds_::Odometry_>;
template class NamedWriter<geometry_msgs::msg::dds_::Twist_>;
template class NamedReader<nav_msgs::msg::dds_::Odometry_>;
template class NamedReader<geometry_msgs::msg::dds_::Twist_>;

template class ServiceServer<casrl_msgs::srv::dds_::Act_Request_, casrl_msgs::srv::dds_::Act_Response_>;
template class ServiceClient<casrl_msgs::srv::dds_::Act_Request_, casrl_msgs::srv::dds_::Act_Response_>;
template class ServiceServer<casrl_msgs::srv::dds_::Checkpoint_Request_, casrl_msgs::srv::dds_::Checkpoint_Response_>;
template class ServiceClient<casrl_msgs::srv::dds_::Checkpoint_Request_, casrl_msgs::srv::dds_::Checkpoint_Response_>;

}  // namespace casrl::transport
