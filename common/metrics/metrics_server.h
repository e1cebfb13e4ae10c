#pragma once
// A process's Prometheus endpoint: GET /metrics answers with a fresh Exposition filled by `fill` (Prometheus
// text format 0.0.4, prometheus-cpp's pull Exposer on civetweb threads), until the server is destroyed (stopped
// and joined in the destructor, also during unwinding). `fill` runs on a server thread, so it must only read
// state that is locked or atomic.
#include <functional>
#include <memory>
#include <string>

#include "metrics/exposition.h"

namespace casrl::metrics {

struct Endpoint {
  std::string addr = "0.0.0.0";
  int port = 0;
};

// "PORT" or "ADDR:PORT" (PORT in [1, 65535], ADDR an IPv4 address or `localhost`); UsageError naming `option`
// and the problem otherwise.
Endpoint parse_endpoint(const std::string& spec, const std::string& option);

using Fill = std::function<void(Exposition&)>;

class MetricsServer {
 public:
  // Listens before returning: UsageError naming `option`, the address and the reason (in use, permission) when
  // the port cannot be bound.
  MetricsServer(const Endpoint& at, Fill fill, const std::string& option);
  ~MetricsServer();
  MetricsServer(const MetricsServer&) = delete;
  MetricsServer& operator=(const MetricsServer&) = delete;
  std::string url() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// `--metrics SPEC` of a process: nullptr when SPEC is empty, else a listening server.
std::unique_ptr<MetricsServer> serve_metrics(const std::string& spec, Fill fill);

}  // namespace casrl::metrics
