#pragma once
// Test support for Prometheus endpoints: a plain HTTP/1.0 GET on loopback (what a scraper does; no HTTP library
// needed for it) and a strict reader of the text exposition format 0.0.4 that the scrape and unit tests check
// against: every sample belongs to a family announced by # HELP and # TYPE, label values are quoted and escaped,
// values parse, and each histogram's buckets are cumulative, end in le="+Inf" and agree with _count.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace casrl::testing {

struct HttpReply {
  int status = 0;  // 0: no answer (refused, timed out)
  std::string body;
};

inline HttpReply http_get(int port, const std::string& path, double timeout_s = 5.0) {
  HttpReply r;
  const int sock = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (sock < 0) return r;
  timeval tv{};
  tv.tv_sec = static_cast<long>(timeout_s);
  tv.tv_usec = static_cast<long>((timeout_s - static_cast<double>(tv.tv_sec)) * 1e6);
  ::setsockopt(sock, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(sock, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  std::string raw;
  if (::connect(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0) {
    const std::string req = "GET " + path + " HTTP/1.0\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
    if (::send(sock, req.data(), req.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(req.size())) {
      char buf[8192];
      ssize_t n = 0;
      while ((n = ::recv(sock, buf, sizeof buf, 0)) > 0) raw.append(buf, static_cast<std::size_t>(n));
    }
  }
  ::close(sock);
  const auto head_end = raw.find("\r\n\r\n");
  if (raw.rfind("HTTP/1.", 0) != 0 || head_end == std::string::npos || raw.size() < 12) return r;
  r.status = std::atoi(raw.c_str() + 9);
  r.body = raw.substr(head_end + 4);
  return r;
}

// The body of GET /metrics, "" when there is no 200 answer.
inline std::string scrape(int port) {
  HttpReply r = http_get(port, "/metrics");
  return r.status == 200 ? r.body : std::string();
}

struct PromSample {
  std::string name;
  std::map<std::string, std::string> labels;
  double value = 0;
};

struct PromExposition {
  std::map<std::string, std::string> type;  // family -> counter | gauge | histogram | summary | untyped
  std::map<std::string, std::string> help;
  std::vector<PromSample> samples;

  // The value of the sample `name` whose labels include every one of `labels`; nullopt when absent.
  std::optional<double> value(const std::string& name, const std::map<std::string, std::string>& labels = {}) const {
    for (const PromSample& s : samples) {
      if (s.name != name) continue;
      bool all = true;
      for (const auto& [k, v] : labels) {
        const auto it = s.labels.find(k);
        all = all && it != s.labels.end() && it->second == v;
      }
      if (all) return s.value;
    }
    return std::nullopt;
  }
  bool has_family(const std::string& family) const { return type.count(family) != 0; }
};

// Throws std::runtime_error naming the line when `text` breaks the format.
inline PromExposition parse_prometheus(const std::string& text) {
  PromExposition e;
  auto fail = [](const std::string& why, const std::string& line) {
    throw std::runtime_error("Prometheus text: " + why + " in line '" + line + "'");
  };
  auto valid_name = [](const std::string& n) {
    if (n.empty() || std::isdigit(static_cast<unsigned char>(n[0]))) return false;
    for (char c : n) {
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == ':')) return false;
    }
    return true;
  };
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) fail("no final newline", text.substr(pos));
    const std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    if (line.empty()) continue;
    if (line[0] == '#') {
      const bool is_help = line.rfind("# HELP ", 0) == 0, is_type = line.rfind("# TYPE ", 0) == 0;
      if (!is_help && !is_type) continue;  // a comment
      const std::string rest = line.substr(7);
      const auto sp = rest.find(' ');
      const std::string fam = rest.substr(0, sp);
      if (!valid_name(fam) || sp == std::string::npos) fail("bad family", line);
      if (is_type) {
        const std::string t = rest.substr(sp + 1);
        if (t != "counter" && t != "gauge" && t != "histogram" && t != "summary" && t != "untyped") fail("bad type", line);
        if (e.type.count(fam) != 0) fail("second # TYPE", line);
        e.type[fam] = t;
      } else {
        e.help[fam] = rest.substr(sp + 1);
      }
      continue;
    }
    PromSample s;
    std::size_t i = 0;
    while (i < line.size() && line[i] != '{' && line[i] != ' ') ++i;
    s.name = line.substr(0, i);
    if (!valid_name(s.name)) fail("bad metric name", line);
    if (i < line.size() && line[i] == '{') {
      ++i;
      while (i < line.size() && line[i] != '}') {
        const auto eq = line.find('=', i);
        if (eq == std::string::npos || eq + 1 >= line.size() || line[eq + 1] != '"') fail("bad label", line);
        const std::string key = line.substr(i, eq - i);
        if (!valid_name(key)) fail("bad label name", line);
        std::string val;
        std::size_t j = eq + 2;
        for (; j < line.size() && line[j] != '"'; ++j) {
          if (line[j] == '\\') {
            if (++j >= line.size()) fail("bad escape", line);
            if (line[j] == 'n') {
              val += '\n';
            } else if (line[j] == '\\' || line[j] == '"') {
              val += line[j];
            } else {
              fail("bad escape", line);
            }
          } else {
            val += line[j];
          }
        }
        if (j >= line.size()) fail("unterminated label value", line);
        s.labels[key] = val;
        i = j + 1;
        if (i < line.size() && line[i] == ',') ++i;
      }
      if (i >= line.size()) fail("unterminated labels", line);
      ++i;
    }
    if (i >= line.size() || line[i] != ' ') fail("no value", line);
    const std::string num = line.substr(i + 1, line.find(' ', i + 1) - i - 1);  // an optional timestamp follows
    char* stop = nullptr;
    s.value = std::strtod(num.c_str(), &stop);
    if (num.empty() || *stop != '\0') fail("bad value", line);
    // The family this sample belongs to: itself, or a histogram's / summary's _bucket, _sum, _count.
    std::string fam = s.name;
    if (e.type.count(fam) == 0) {
      for (const char* suffix : {"_bucket", "_sum", "_count"}) {
        const std::string suf = suffix;
        if (fam.size() > suf.size() && fam.compare(fam.size() - suf.size(), suf.size(), suf) == 0) {
          const std::string base = fam.substr(0, fam.size() - suf.size());
          if (e.type.count(base) != 0 && (e.type[base] == "histogram" || e.type[base] == "summary")) fam = base;
        }
      }
    }
    if (e.type.count(fam) == 0) fail("sample without # TYPE", line);
    if (e.help.count(fam) == 0) fail("sample without # HELP", line);
    if (e.type[fam] == "histogram" && s.name == fam + "_bucket" && s.labels.count("le") == 0) fail("bucket without le", line);
    e.samples.push_back(std::move(s));
  }
  // Histograms: per label set, buckets cumulative in le order, the last le="+Inf", equal to _count.
  for (const auto& [fam, t] : e.type) {
    if (t != "histogram") continue;
    std::map<std::map<std::string, std::string>, std::vector<std::pair<double, double>>> buckets;
    for (const PromSample& s : e.samples) {
      if (s.name != fam + "_bucket") continue;
      auto key = s.labels;
      key.erase("le");
      const std::string le = s.labels.at("le");
      buckets[key].emplace_back(le == "+Inf" ? std::numeric_limits<double>::infinity() : std::strtod(le.c_str(), nullptr), s.value);
    }
    for (auto& [key, b] : buckets) {
      std::sort(b.begin(), b.end());
      for (std::size_t k = 1; k < b.size(); ++k) {
        if (b[k].second < b[k - 1].second) throw std::runtime_error("Prometheus text: " + fam + " buckets not cumulative");
      }
      if (b.empty() || !std::isinf(b.back().first)) throw std::runtime_error("Prometheus text: " + fam + " has no +Inf bucket");
      const auto count = e.value(fam + "_count", key);
      if (!count || *count != b.back().second) throw std::runtime_error("Prometheus text: " + fam + "_count != +Inf bucket");
      if (!e.value(fam + "_sum", key)) throw std::runtime_error("Prometheus text: " + fam + " has no _sum");
    }
  }
  return e;
}

}  // namespace casrl::testing
