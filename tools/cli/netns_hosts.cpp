#include "netns_hosts.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <sched.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <csignal>
#include <fstream>
#include <sstream>

#include "commands.h"
#include "core/subprocess.h"

namespace casrl::cli {

namespace {
constexpr const char* kNamePrefix = "casrl-chaos-";
}

NetnsHosts::NetnsHosts(int workers, std::filesystem::path log) : log_(std::move(log)), workers_(workers) {
  ip_exe_ = find_system_exe("ip");
  if (ip_exe_.empty()) throw NetnsUnavailable("cannot create network namespaces: iproute2 (ip) is not installed");
  prefix_ = fmt::format("{}{}-", kNamePrefix, ::getpid());
  sw_ns_ = prefix_ + "sw";
  learner_ns_ = prefix_ + "l";
  // A private /24 per run (10.232.x: the netns fleet test uses 10.231.x); only inside namespaces made here.
  const std::string net = fmt::format("10.232.{}", ::getpid() % 250 + 1);
  learner_ip_ = net + ".1";
  remove_stale();
  int rc = 0;
  const std::string out = ip_capture({"netns", "add", sw_ns_}, &rc);
  if (rc != 0) throw NetnsUnavailable("cannot create network namespaces: " + (out.empty() ? "ip netns add failed" : out));
  created_.push_back(sw_ns_);
  try {
    ip({"-n", sw_ns_, "link", "set", "lo", "up"});
    const std::string br = ip_capture({"-n", sw_ns_, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0"}, &rc);
    if (rc != 0) throw NetnsUnavailable("cannot create a bridge in a network namespace: " + br);
    ip({"-n", sw_ns_, "link", "set", "br0", "up"});
    for (int h = 0; h <= workers; ++h) {
      const std::string ns = h == 0 ? learner_ns_ : worker_ns(h);
      const std::string port = h == 0 ? "port-l" : fmt::format("port-w{}", h);
      ip({"netns", "add", ns});
      created_.push_back(ns);
      const std::string veth =
          ip_capture({"-n", sw_ns_, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", ns}, &rc);
      if (rc != 0) throw NetnsUnavailable("cannot create veth pairs in network namespaces: " + veth);
      ip({"-n", sw_ns_, "link", "set", port, "master", "br0", "up"});
      ip({"-n", ns, "link", "set", "lo", "up"});
      ip({"-n", ns, "addr", "add", fmt::format("{}.{}/24", net, h + 1), "dev", "eth0"});
      ip({"-n", ns, "link", "set", "eth0", "up"});
    }
  } catch (...) {
    for (auto it = created_.rbegin(); it != created_.rend(); ++it) ip_capture({"netns", "del", *it}, &rc);
    throw;
  }
  spdlog::info("chaos: network namespaces {}{{sw,l,w1..w{}}}, subnet {}.0/24, learner host {}", prefix_, workers, net,
               learner_ip_);
}

NetnsHosts::~NetnsHosts() {
  try {
    int rc = 0;
    for (const auto& ns : created_) {
      int ip_pid = 0;  // `ip netns pids` of the learner host lists itself (it runs there, as this process does)
      std::stringstream pids(ip_capture({"netns", "pids", ns}, &rc, &ip_pid));
      for (int pid = 0; pids >> pid;) {
        if (pid != ::getpid() && pid != ip_pid) {
          spdlog::warn("chaos: killing process {} left in namespace {}", pid, ns);
          ::kill(pid, SIGKILL);
        }
      }
    }
    for (auto it = created_.rbegin(); it != created_.rend(); ++it) {
      const std::string out = ip_capture({"netns", "del", *it}, &rc);
      if (rc != 0) spdlog::warn("chaos: could not delete network namespace {}: {}", *it, out);
    }
  } catch (const std::exception& e) {
    spdlog::error("chaos: removing the network namespaces {}*: {} (a later chaos run removes them)", prefix_, e.what());
  }
}

std::string NetnsHosts::worker_ns(int worker) const { return fmt::format("{}w{}", prefix_, worker); }

void NetnsHosts::enter_learner_host() {
  const std::string path = "/run/netns/" + learner_ns_;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error("cannot open " + path);
  const int rc = ::setns(fd, CLONE_NEWNET);
  ::close(fd);
  if (rc != 0) throw NetnsUnavailable("cannot enter network namespace " + learner_ns_);
}

void NetnsHosts::set_worker_link(int worker, bool up) {
  ip({"-n", worker_ns(worker), "link", "set", "eth0", up ? "up" : "down"});
}

std::vector<int> NetnsHosts::worker_pids(int worker) const {
  int rc = 0;
  std::stringstream ss(ip_capture({"netns", "pids", worker_ns(worker)}, &rc));
  std::vector<int> out;
  for (int pid = 0; ss >> pid;) out.push_back(pid);
  return out;
}

void NetnsHosts::ip(const std::vector<std::string>& args) const {
  int rc = 0;
  const std::string out = ip_capture(args, &rc);
  if (rc != 0) {
    std::string cmd = "ip";
    for (const auto& a : args) cmd += " " + a;
    throw Error(fmt::format("`{}` failed: {}", cmd, out));
  }
}

std::string NetnsHosts::ip_capture(const std::vector<std::string>& args, int* rc, int* child) const {
  const std::filesystem::path out_file = log_.string() + ".out";
  std::filesystem::remove(out_file);
  std::vector<std::string> argv = {ip_exe_};
  argv.insert(argv.end(), args.begin(), args.end());
  Subprocess p(argv, out_file);
  if (child != nullptr) *child = p.pid();
  const auto st = p.wait(20);
  std::stringstream ss;
  ss << std::ifstream(out_file).rdbuf();
  std::string out = ss.str();
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  std::ofstream(log_, std::ios::app) << "ip" << [&] {
    std::string s;
    for (const auto& a : args) s += " " + a;
    return s;
  }() << (out.empty() ? "" : "\n  ") << out << "\n";
  *rc = st && exited_ok(*st) ? 0 : 1;
  return out;
}

// Namespaces of an earlier chaos run that was SIGKILLed (no destructor ran): those whose owner pid is gone.
void NetnsHosts::remove_stale() const {
  int rc = 0;
  std::stringstream ss(ip_capture({"netns", "list"}, &rc));
  for (std::string line; std::getline(ss, line);) {
    const std::string name = line.substr(0, line.find(' '));
    if (name.rfind(kNamePrefix, 0) != 0) continue;
    const std::string rest = name.substr(std::char_traits<char>::length(kNamePrefix));
    const int owner = std::atoi(rest.c_str());
    if (owner > 0 && (owner == ::getpid() || ::kill(owner, 0) != 0)) {
      spdlog::info("chaos: removing stale network namespace {} (its run, pid {}, is gone)", name, owner);
      ip_capture({"netns", "del", name}, &rc);
    }
  }
}

}  // namespace casrl::cli
