// metrics::MetricsServer (prometheus-cpp's pull Exposer): GET /metrics serves a fresh exposition per scrape,
// bad --metrics values and a port in use are refused with errors naming the problem, and the destructor stops it.
#include <casrl.h>
#include <catch2/catch.hpp>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>

#include "../support/prometheus_text.h"
#include "core/error.h"
#include "metrics/metrics_server.h"

namespace metrics = casrl::metrics;
using Catch::Matchers::Contains;

namespace {

// A port that listens (held by this object) so a server on it must fail; another process may race for it.
struct HeldPort {
  int sock = -1;
  int port = -1;
  HeldPort() {
    sock = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof addr;
    if (::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0 && ::listen(sock, 4) == 0 &&
        ::getsockname(sock, reinterpret_cast<sockaddr*>(&addr), &len) == 0) {
      port = ntohs(addr.sin_port);
    }
  }
  ~HeldPort() { ::close(sock); }
};

// A server on some free loopback port (retried: another process may take a probed port first).
std::unique_ptr<metrics::MetricsServer> serve_somewhere(metrics::Fill fill, int& port) {
  for (int attempt = 0; attempt < 10; ++attempt) {
    int p = -1;
    {
      HeldPort probe;
      p = probe.port;
    }
    try {
      auto s = std::make_unique<metrics::MetricsServer>(metrics::Endpoint{"127.0.0.1", p}, fill, "--metrics");
      port = p;
      return s;
    } catch (const casrl::UsageError&) {
    }
  }
  return nullptr;
}

}  // namespace

TEST_CASE("a --metrics value parses to an address and port or names what is wrong", "[metrics]") {
  const auto e = metrics::parse_endpoint("9464", "--metrics");
  CHECK(e.addr == "0.0.0.0");
  CHECK(e.port == 9464);
  const auto l = metrics::parse_endpoint("127.0.0.1:1", "--metrics");
  CHECK(l.addr == "127.0.0.1");
  CHECK(l.port == 1);
  CHECK(metrics::parse_endpoint("localhost:65535", "--metrics").addr == "127.0.0.1");
  CHECK_THROWS_WITH(metrics::parse_endpoint("0", "--metrics"), Contains("--metrics 0: port '0' is not a number in [1, 65535]"));
  CHECK_THROWS_WITH(metrics::parse_endpoint("65536", "--metrics"), Contains("port '65536'"));
  CHECK_THROWS_WITH(metrics::parse_endpoint("-5", "--metrics"), Contains("port '-5'"));
  CHECK_THROWS_WITH(metrics::parse_endpoint("94x4", "--metrics"), Contains("port '94x4'"));
  CHECK_THROWS_WITH(metrics::parse_endpoint("", "--metrics"), Contains("port ''"));
  CHECK_THROWS_WITH(metrics::parse_endpoint("127.0.0.1:", "--metrics"), Contains("port ''"));
  CHECK_THROWS_WITH(metrics::parse_endpoint(":9464", "--metrics"), Contains("--metrics :9464: empty address"));
  CHECK_THROWS_WITH(metrics::parse_endpoint("999.1.1.1:9464", "--metrics"),
                    Contains("address '999.1.1.1' is not an IPv4 address"));
  CHECK_THROWS_WITH(metrics::parse_endpoint("metrics.example:9464", "--metrics"),
                    Contains("address 'metrics.example' is not an IPv4 address"));
}

TEST_CASE("the server answers every scrape with a fresh exposition until it is destroyed", "[metrics]") {
  std::atomic<int> scrapes{0};
  int port = -1;
  auto server = serve_somewhere(
      [&scrapes](metrics::Exposition& e) {
        const int n = ++scrapes;
        e.counter("casrl_test_scrapes_total", "Scrapes seen by the fill function", n);
        casrl::wire::HistogramCounts h;
        h.counts(std::vector<std::uint64_t>(metrics::kServerBatchRequests.bounds.size() + 1, 0));
        h.counts()[1] = static_cast<std::uint64_t>(n);  // le="2"
        h.sum(2.0 * n);
        e.histogram(metrics::kServerBatchRequests, h, {{"server", "t"}});
      },
      port);
  REQUIRE(server != nullptr);
  CHECK(server->url() == "http://127.0.0.1:" + std::to_string(port) + "/metrics");
  for (int i = 1; i <= 3; ++i) {
    const std::string body = casrl::testing::scrape(port);
    INFO(body);
    const auto p = casrl::testing::parse_prometheus(body);
    CHECK(p.value("casrl_test_scrapes_total") == static_cast<double>(i));
    CHECK(p.value("casrl_policy_server_batch_requests_bucket", {{"server", "t"}, {"le", "1"}}) == 0.0);
    CHECK(p.value("casrl_policy_server_batch_requests_bucket", {{"server", "t"}, {"le", "2"}}) == i);
    CHECK(p.value("casrl_policy_server_batch_requests_count", {{"server", "t"}}) == i);
    CHECK(p.value("casrl_policy_server_batch_requests_sum", {{"server", "t"}}) == 2.0 * i);
  }
  CHECK(casrl::testing::http_get(port, "/nothing-here").status == 404);
  server.reset();
  CHECK(casrl::testing::http_get(port, "/metrics", 1.0).status == 0);  // nobody listens any more
}

TEST_CASE("a port in use is refused with a message naming the option, the address and the reason", "[metrics]") {
  HeldPort held;
  REQUIRE(held.port > 0);
  const std::string at = "127.0.0.1:" + std::to_string(held.port);
  CHECK_THROWS_WITH(metrics::serve_metrics(at, [](metrics::Exposition&) {}),
                    Contains("--metrics " + at + ": cannot listen on " + at + " (address in use)"));
  CHECK_THROWS_WITH(
      metrics::MetricsServer(metrics::Endpoint{"127.0.0.1", held.port}, [](metrics::Exposition&) {}, "--prometheus"),
      Contains("--prometheus " + std::to_string(held.port) + ": cannot listen on " + at));
  // An address that is not this host's (TEST-NET-1, never assigned).
  CHECK_THROWS_WITH(metrics::serve_metrics("192.0.2.1:9464", [](metrics::Exposition&) {}),
                    Contains("cannot listen on 192.0.2.1:9464 (not an address of this host)"));
  CHECK(metrics::serve_metrics("", [](metrics::Exposition&) {}) == nullptr);  // --metrics not given: off
}
