#include "metrics/metrics_server.h"

#include <arpa/inet.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <prometheus/collectable.h>
#include <prometheus/exposer.h>
#include <prometheus/metric_family.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "core/error.h"

namespace casrl::metrics {

Endpoint parse_endpoint(const std::string& spec, const std::string& option) {
  Endpoint e;
  std::string port = spec;
  if (const auto colon = spec.rfind(':'); colon != std::string::npos) {
    e.addr = spec.substr(0, colon);
    port = spec.substr(colon + 1);
    if (e.addr.empty()) throw UsageError(fmt::format("{} {}: empty address before ':'", option, spec));
  }
  std::size_t used = 0;
  long v = 0;
  try {
    v = std::stol(port, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (port.empty() || used != port.size() || v < 1 || v > 65535) {
    throw UsageError(fmt::format("{} {}: port '{}' is not a number in [1, 65535] (expected PORT or ADDR:PORT)",
                                 option, spec, port));
  }
  e.port = static_cast<int>(v);
  if (e.addr == "localhost") e.addr = "127.0.0.1";
  in_addr parsed{};
  if (::inet_pton(AF_INET, e.addr.c_str(), &parsed) != 1) {
    throw UsageError(fmt::format("{} {}: address '{}' is not an IPv4 address (such as 0.0.0.0, 127.0.0.1 or a "
                                 "pod's IP)", option, spec, e.addr));
  }
  return e;
}

namespace {

// What the exposer serves: a fresh exposition per scrape.
class FillCollectable : public prometheus::Collectable {
 public:
  explicit FillCollectable(Fill fill) : fill_(std::move(fill)) {}
  std::vector<prometheus::MetricFamily> Collect() const override {
    try {
      Exposition e;
      fill_(e);
      return e.collect();
    } catch (const std::exception& ex) {  // never into civetweb's C frames; the scrape gets no casrl metrics
      spdlog::error("metrics: cannot build the exposition: {}", ex.what());
      return {};
    }
  }

 private:
  Fill fill_;
};

// Why `at` cannot be bound, for the error message (civetweb only says it failed): a plain bind of the same
// address, with civetweb's SO_REUSEADDR, reports the errno.
std::string bind_failure(const Endpoint& at) {
  const int sock = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (sock < 0) return std::strerror(errno);
  int yes = 1;
  ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(at.port));
  ::inet_pton(AF_INET, at.addr.c_str(), &addr.sin_addr);
  std::string why = "in use?";
  if (::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    const int err = errno;
    if (err == EADDRINUSE) {
      why = "address in use";
    } else if (err == EACCES) {
      why = "permission denied: ports below 1024 need root";
    } else if (err == EADDRNOTAVAIL) {
      why = "not an address of this host";
    } else {
      why = std::strerror(err);
    }
  }
  ::close(sock);
  return why;
}

}  // namespace

struct MetricsServer::Impl {
  Endpoint at;
  std::shared_ptr<FillCollectable> collectable;
  std::unique_ptr<prometheus::Exposer> exposer;
};

MetricsServer::MetricsServer(const Endpoint& at, Fill fill, const std::string& option)
    : impl_(std::make_unique<Impl>()) {
  impl_->at = at;
  impl_->collectable = std::make_shared<FillCollectable>(std::move(fill));
  const std::string listen = fmt::format("{}:{}", at.addr, at.port);
  try {
    // civetweb binds with SO_REUSEADDR only (no SO_REUSEPORT), so a port another process listens on is refused
    // instead of shared (with SO_REUSEPORT the kernel would split the scrapes between the two listeners).
    impl_->exposer = std::make_unique<prometheus::Exposer>(listen, 2);
  } catch (const std::exception&) {
    const std::string spec = option == "--prometheus" ? std::to_string(at.port) : listen;
    throw UsageError(fmt::format("{} {}: cannot listen on {} ({})", option, spec, listen, bind_failure(at)));
  }
  impl_->exposer->RegisterCollectable(impl_->collectable);
  spdlog::info("Prometheus metrics on {}", url());
}

MetricsServer::~MetricsServer() {
  // The exposer (its civetweb threads) goes first: no scrape can reach the collectable after this.
  impl_->exposer.reset();
}

std::string MetricsServer::url() const {
  return fmt::format("http://{}:{}/metrics", impl_->at.addr, impl_->at.port);
}

std::unique_ptr<MetricsServer> serve_metrics(const std::string& spec, Fill fill) {
  if (spec.empty()) return nullptr;
  return std::make_unique<MetricsServer>(parse_endpoint(spec, "--metrics"), std::move(fill), "--metrics");
}

}  // namespace casrl::metrics
