// `cmake --install` puts casrl::policy (header + shared library + CMake package config) in a prefix; a project
// outside casrl builds against it with find_package(casrl) and reproduces the policy server's actions exactly.
#include <casrl.h>
#include <casrl_ros.h>
#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>

#include "../support/fleet.h"
#include "policy/policy_internal.h"
#include "policy/policy_wire.h"
#include "sim/scenario.h"
#include "transport/rpc.h"

namespace fs = std::filesystem;
namespace policy = casrl::policy;
using casrl::testing::Fleet;
using ActRequest = casrl_msgs::srv::dds_::Act_Request_;
using ActReply = casrl_msgs::srv::dds_::Act_Response_;

namespace {

const int kDomainBase = casrl::testing::domain_base();

int sh(const std::string& cmd) {
  INFO(cmd);
  return std::system(cmd.c_str());
}

// cmake is not a casrl process: the tsan test preset's LD_PRELOAD (an instrumented shim) would crash it.
const std::string kCmake = "env -u LD_PRELOAD cmake";

std::string fmt17(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

}  // namespace

TEST_CASE("an outside project links the installed casrl::policy and reproduces the server's actions", "[install]") {
  const fs::path tmp = fs::temp_directory_path() / ("casrl-install-" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  const fs::path prefix = tmp / "prefix";
  const fs::path log = tmp / "log.txt";
  const std::string q = " >>" + log.string() + " 2>&1";
  INFO(casrl::testing::slurp(log));
  REQUIRE(sh(kCmake + " --install " + std::string(CASRL_BINARY_DIR) + " --prefix " + prefix.string() + q) == 0);
  REQUIRE(fs::exists(prefix / "include" / "casrl" / "policy.h"));
  // The public header needs neither DDS nor protobuf.
  const std::string header = casrl::testing::slurp(prefix / "include" / "casrl" / "policy.h");
  {
    std::istringstream hs(header);
    std::string l;
    while (std::getline(hs, l)) {
      if (l.rfind("#include", 0) != 0) continue;
      CAPTURE(l);
      REQUIRE(std::regex_match(l, std::regex("#include <[a-z_]+>")));  // standard headers only: no DDS, protobuf, casrl
    }
  }
  const fs::path src = fs::path(CASRL_SOURCE_DIR) / "tests" / "install" / "outside_project";
  const fs::path build = tmp / "build";
  REQUIRE(sh(kCmake + " -S " + src.string() + " -B " + build.string() + " -DCMAKE_PREFIX_PATH=" + prefix.string() +
             " -DCMAKE_BUILD_TYPE=Release" + q) == 0);
  REQUIRE(sh(kCmake + " --build " + build.string() + q) == 0);

  // States of a 4-agent circle at a few steps, greedy and sampled.
  const fs::path model = fs::path(CASRL_SOURCE_DIR) / "models" / "casrl-cpu.ckpt";
  std::vector<policy::RobotState> states;
  casrl::sim::World w;
  w.reset(casrl::sim::demo_circle(4, 4.0));
  for (int step = 0; step < 12; ++step) {
    for (int i = 0; i < 4; ++i) {
      policy::RobotState s = policy::state_of(w, i);
      s.sample = step % 3 == 2;
      s.seed = static_cast<std::uint64_t>(100 * step + i);
      states.push_back(s);
    }
    std::vector<casrl::sim::Action> a(4, casrl::sim::Action{0.7, -0.08, false});
    w.step(a, 1.0);
  }
  std::string lines;
  for (const auto& s : states) {
    lines += fmt17(s.x_m) + " " + fmt17(s.y_m) + " " + fmt17(s.heading_rad) + " " + fmt17(s.vx_mps) + " " +
             fmt17(s.vy_mps) + " " + fmt17(s.goal_x_m) + " " + fmt17(s.goal_y_m) + " " + fmt17(s.pref_speed_mps) + " " +
             fmt17(s.radius_m) + " " + (s.sample ? "1" : "0") + " " + std::to_string(s.seed) + " " +
             std::to_string(s.neighbours.size());
    for (const auto& n : s.neighbours) {
      lines += " " + fmt17(n.x_m) + " " + fmt17(n.y_m) + " " + fmt17(n.vx_mps) + " " + fmt17(n.vy_mps) + " " +
               fmt17(n.radius_m);
    }
    lines += "\n";
  }
  std::ofstream(tmp / "states.txt") << lines;
  const fs::path out = tmp / "actions.txt";
  REQUIRE(sh((build / "outside_robot").string() + " " + model.string() + " " + (tmp / "states.txt").string() + " >" +
             out.string() + " 2>>" + log.string()) == 0);
  std::istringstream got(casrl::testing::slurp(out));

  // The same states asked of the policy server.
  const int domain = kDomainBase + 34;
  Fleet f(domain, "install-serve");
  f.start("server", {casrl::testing::kBin + "/policy_server/casrl-policy-server", "--domain", std::to_string(domain),
                     "--checkpoint", model.string()});
  casrl::transport::ServiceClient<ActRequest, ActReply> client(f.participant(), casrl::transport::Service::kAct);
  REQUIRE(client.wait_for_server(30));
  int same = 0;
  for (std::size_t k = 0; k < states.size(); ++k) {
    int action = -9, status = -9;
    double speed = 0, dheading = 0;
    long long version = -9;
    REQUIRE(got >> action >> speed >> dheading >> version >> status);
    ActRequest rq;
    policy::to_wire(states[k], static_cast<std::uint32_t>(k), "", rq);
    ActReply rep;
    REQUIRE(client.call(rq, rep, 10));
    CAPTURE(k, rep.error_message());
    REQUIRE(rep.error_code() == status);
    REQUIRE(rep.action() == action);
    REQUIRE(rep.speed_mps() == speed);
    REQUIRE(rep.dheading_rad() == dheading);
    REQUIRE(rep.policy_version() == version);
    ++same;
  }
  REQUIRE(same == static_cast<int>(states.size()));
  std::error_code ec;
  fs::remove_all(tmp, ec);
}
