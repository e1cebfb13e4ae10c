// `casrl robots`: the paper's robot scenarios (swap2x2, random4, circle4; section IV-D) as a ROS 2-style fleet on
// DDS: this process is the world, every robot is its own process (`casrl robots --role robot --id K`), and a
// policy server (casrl-policy-server) decides. The world publishes every robot's odometry on rt/robotK/odom
// (nav_msgs/Odometry shape; twist in the odom frame), each robot reads its own and the others' odometry, asks the
// server (service casrl/act) and publishes rt/robotK/cmd_vel (geometry_msgs/Twist: linear.x speed, angular.z =
// heading change / dt); the world steps when every robot has answered, so the run is deterministic and identical
// to the in-process `casrl demo` / eval run of the same checkpoint (tests/integration/robots_test.cpp).
#include <casrl_ros.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>

#include "commands.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/signals.h"
#include "core/subprocess.h"
#include "core/teardown_deadline.h"
#include "eval/harness.h"
#include "eval/svg.h"
#include "policy/policy_wire.h"
#include "sim/scenario.h"
#include "sim/testcases.h"
#include "transport/dds.h"
#include "transport/rpc.h"
#include "transport/secure_option.h"

namespace casrl::cli {

namespace fs = std::filesystem;

namespace {

using Odometry = nav_msgs::msg::dds_::Odometry_;
using Twist = geometry_msgs::msg::dds_::Twist_;
using ActRequest = casrl_msgs::srv::dds_::Act_Request_;
using ActReply = casrl_msgs::srv::dds_::Act_Response_;
constexpr double kDt = 0.2;

struct RobotsArgs {
  std::string scenario = "circle4";
  std::string policy;
  std::string svg_dir = "robots_out";
  std::string role = "world";
  int id = -1;
  int domain = -1;
  bool external_server = false;
  double timeout_s = 30;
  double connect_timeout_s = 60;  // robots and world joining over DDS (sanitizer builds need longer)
  transport::SecureOption secure;  // world: robots-world; robot K: robot-K; the server it starts: policy-server
};

std::string robot_identity(int k) { return fmt::format("robot-{}", k); }

std::string odom_topic(int k) { return fmt::format("rt/robot{}/odom", k); }
std::string cmd_topic(int k) { return fmt::format("rt/robot{}/cmd_vel", k); }

// The scenario's agents and the SVG title the in-process run draws for it.
sim::TestCase robot_case(const std::string& scenario) {
  if (scenario == "circle4") return {0, sim::demo_circle(4, 4.0)};   // = casrl demo --formation circle --agents 4
  if (scenario == "swap2x2") return {0, sim::demo_pair_swaps(2)};    // = casrl demo --formation swap --agents 4
  if (scenario == "random4") {
    const fs::path p = sim::test_case_path(shared_dir() / "data" / "testcases", 4);
    return sim::load_test_cases(p).front();  // case 0 of the paper's 4-agent set
  }
  throw UsageError("unknown --scenario '" + scenario + "' (expected swap2x2, random4 or circle4)");
}

std::string robot_title(const std::string& scenario, const std::string& policy) {
  if (scenario == "circle4") return fmt::format("circle 4 agents, {}", policy);
  if (scenario == "swap2x2") return fmt::format("swap 4 agents, {}", policy);
  return fmt::format("random 4 agents (case 0), {}", policy);
}

void fill_odometry(const sim::Agent& a, std::int64_t step, int k, Odometry& o) {
  const double t = static_cast<double>(step) * kDt;
  o.header().stamp().sec(static_cast<std::int32_t>(std::floor(t)));
  o.header().stamp().nanosec(static_cast<std::uint32_t>(std::llround((t - std::floor(t)) * 1e9)));
  o.header().frame_id("odom");
  o.child_frame_id("odom");  // the twist below is in the odom (world) frame
  o.pose().pose().position().x(a.px);
  o.pose().pose().position().y(a.py);
  o.pose().pose().position().z(0);
  o.pose().pose().orientation().x(0);
  o.pose().pose().orientation().y(0);
  o.pose().pose().orientation().z(std::sin(a.heading_rad / 2));
  o.pose().pose().orientation().w(std::cos(a.heading_rad / 2));
  o.twist().twist().linear().x(a.vx);
  o.twist().twist().linear().y(a.vy);
  o.twist().twist().angular().z(0);
  (void)k;
}

std::int64_t step_of(const Odometry& o) {
  return std::llround((o.header().stamp().sec() + o.header().stamp().nanosec() * 1e-9) / kDt);
}

// The world's side of a step: publish every robot's odometry, wait for every robot's command.
class RemoteRobots final : public sim::Policy {
 public:
  RemoteRobots(transport::Participant& p, int n, double timeout_s, const std::atomic<bool>& stop)
      : n_(n), timeout_s_(timeout_s), stop_(stop), got_(static_cast<std::size_t>(n)) {
    for (int k = 0; k < n; ++k) {
      odom_.push_back(std::make_unique<transport::NamedWriter<Odometry>>(p, odom_topic(k)));
      cmd_.push_back(std::make_unique<transport::NamedReader<Twist>>(p, cmd_topic(k), [this, k](Twist& t) {
        std::lock_guard<std::mutex> lock(mu_);
        got_[static_cast<std::size_t>(k)].push_back(t);
        cv_.notify_all();
      }));
    }
  }
  ~RemoteRobots() override {
    cmd_.clear();
    odom_.clear();
  }
  std::string name() const override { return "robots over DDS"; }

  // Every robot subscribed to every odometry topic and publishes its commands.
  bool wait_connected(double timeout_s) {
    return transport::wait_until(
        [&] {
          for (int k = 0; k < n_; ++k) {
            if (odom_[static_cast<std::size_t>(k)]->matched() < n_ || cmd_[static_cast<std::size_t>(k)]->matched() < 1) {
              return false;
            }
          }
          return true;
        },
        timeout_s, &stop_);
  }

  void decide(const sim::World& world, std::span<const int> agents, std::span<sim::Action> actions) override {
    Odometry o;
    for (int k = 0; k < n_; ++k) {
      fill_odometry(world.agent(k), world.steps(), k, o);
      if (!odom_[static_cast<std::size_t>(k)]->write(o)) throw Error(fmt::format("cannot publish {}", odom_topic(k)));
    }
    // Every robot answers every step (done robots too, their command is not used), one command per step.
    std::unique_lock<std::mutex> lock(mu_);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s_);
    for (int k = 0; k < n_; ++k) {
      while (got_[static_cast<std::size_t>(k)].empty()) {
        if (stop_.load()) throw Error("interrupted");
        if (cv_.wait_until(lock, deadline) == std::cv_status::timeout && got_[static_cast<std::size_t>(k)].empty()) {
          throw Error(fmt::format("robot {} sent no command for step {} within {:.0f} s", k, world.steps(), timeout_s_));
        }
      }
    }
    std::vector<Twist> cmds(static_cast<std::size_t>(n_));
    for (int k = 0; k < n_; ++k) {
      cmds[static_cast<std::size_t>(k)] = got_[static_cast<std::size_t>(k)].front();
      got_[static_cast<std::size_t>(k)].pop_front();
    }
    for (std::size_t r = 0; r < agents.size(); ++r) {
      const Twist& t = cmds[static_cast<std::size_t>(agents[r])];
      actions[r] = sim::Action{t.linear().x(), t.angular().z() * kDt, false};
    }
  }

 private:
  int n_;
  double timeout_s_;
  const std::atomic<bool>& stop_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::deque<Twist>> got_;
  std::vector<std::unique_ptr<transport::NamedWriter<Odometry>>> odom_;
  std::vector<std::unique_ptr<transport::NamedReader<Twist>>> cmd_;
};

// One robot: its own and the others' odometry in, the server's decision out as cmd_vel.
int run_robot(const RobotsArgs& a, int domain) {
  const sim::TestCase tc = robot_case(a.scenario);
  const int n = static_cast<int>(tc.agents.size());
  if (a.id < 0 || a.id >= n) throw UsageError(fmt::format("--id must be in [0, {})", n));
  std::atomic<bool>& stop = install_stop_handlers();
  a.secure.apply(robot_identity(a.id));
  std::mutex mu;
  std::condition_variable cv;
  std::vector<std::map<std::int64_t, Odometry>> odom(static_cast<std::size_t>(n));
  // This robot's DDS side: its participant, the act client, its command writer, every robot's odometry reader.
  struct Link {
    TeardownDeadline teardown{"casrl robots (robot)"};  // first member: destroyed last
    transport::Participant p;
    transport::ServiceClient<ActRequest, ActReply> client;
    transport::NamedWriter<Twist> cmd;
    std::vector<std::unique_ptr<transport::NamedReader<Odometry>>> readers;
    TeardownArm arm_teardown{teardown};  // last member: destroyed first
    Link(int domain, int id, int n, const std::function<void(int, Odometry&)>& on_odom)
        : p({domain}, fmt::format("casrl-robot-{}", id)), client(p, transport::Service::kAct), cmd(p, cmd_topic(id)) {
      for (int j = 0; j < n; ++j) {
        readers.push_back(std::make_unique<transport::NamedReader<Odometry>>(
            p, odom_topic(j), [on_odom, j](Odometry& o) { on_odom(j, o); }));
      }
    }
    bool connected() const {
      if (!client.server_matched() || cmd.matched() < 1) return false;
      return std::all_of(readers.begin(), readers.end(), [](const auto& r) { return r->matched() >= 1; });
    }
  };
  auto on_odom = [&](int j, Odometry& o) {
    std::lock_guard<std::mutex> lock(mu);
    odom[static_cast<std::size_t>(j)][step_of(o)] = o;
    cv.notify_all();
  };
  // Secured, Fast DDS 2.9 leaves a few handshakes stuck forever when several participants start together
  // (docs/security.md, handshake watchdog); the request/reply endpoints are raw entities the watchdog cannot
  // re-create, so a robot not connected to the server and the world after 10 s re-creates its whole link (a new
  // GUID gets a new handshake). Nothing is exchanged before the world sees every robot, so nothing is lost.
  std::unique_ptr<Link> link;
  // Declared outside the work: an error is logged (report_errors_now) before the link is destroyed.
  return report_errors_now([&] {
    const auto give_up =
        std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                               std::chrono::duration<double>(a.connect_timeout_s));
    for (int attempt = 0; !stop.load(); ++attempt) {
      link.reset();
      link = std::make_unique<Link>(domain, a.id, n, on_odom);
      const double left_s = std::chrono::duration<double>(give_up - std::chrono::steady_clock::now()).count();
      const double wait_s = a.secure.enabled() ? std::min(10.0, left_s) : left_s;
      if (transport::wait_until([&] { return link->connected(); }, std::max(0.0, wait_s), &stop)) break;
      if (stop.load()) break;
      if (std::chrono::steady_clock::now() >= give_up) {
        if (!link->client.server_matched()) {
          throw Error(fmt::format("no policy server answered on the DDS domain within {:.0f} s", a.connect_timeout_s) +
                      (a.secure.enabled() ? "" : " (a secured policy server is invisible without --secure DIR)"));
        }
        throw Error(fmt::format("the world did not connect within {:.0f} s", a.connect_timeout_s));
      }
      spdlog::warn("robot {}: not connected to the policy server and the world after {:.0f} s (DDS-Security handshake "
                   "stuck?); re-creating its participant (attempt {})",
                   a.id, wait_s, attempt + 2);
    }
    if (stop.load()) return 0;
    auto& client = link->client;
    auto& cmd = link->cmd;
    const sim::AgentSpec& me = tc.agents[static_cast<std::size_t>(a.id)];
    for (std::int64_t step = 0; !stop.load(); ++step) {
      std::vector<Odometry> now(static_cast<std::size_t>(n));
      {
        std::unique_lock<std::mutex> lock(mu);
        // Short waits: a stop signal does not notify the condition variable.
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(600);
        bool all = false;
        while (!stop.load() && !all && std::chrono::steady_clock::now() < deadline) {
          all = cv.wait_for(lock, std::chrono::milliseconds(50), [&] {
            for (const auto& m : odom) {
              if (m.count(step) == 0) return false;
            }
            return true;
          });
        }
        if (stop.load()) break;
        if (!all) throw Error(fmt::format("no odometry for step {} within 600 s", step));
        for (int j = 0; j < n; ++j) {
          auto& m = odom[static_cast<std::size_t>(j)];
          now[static_cast<std::size_t>(j)] = m.at(step);
          m.erase(m.begin(), m.upper_bound(step));
        }
      }
      policy::RobotState s;
      const Odometry& o = now[static_cast<std::size_t>(a.id)];
      s.x_m = o.pose().pose().position().x();
      s.y_m = o.pose().pose().position().y();
      s.heading_rad = 2.0 * std::atan2(o.pose().pose().orientation().z(), o.pose().pose().orientation().w());
      s.vx_mps = o.twist().twist().linear().x();
      s.vy_mps = o.twist().twist().linear().y();
      s.goal_x_m = me.goal_x;
      s.goal_y_m = me.goal_y;
      s.pref_speed_mps = me.pref_speed_mps;
      s.radius_m = me.radius_m;
      for (int j = 0; j < n; ++j) {
        if (j == a.id) continue;
        const Odometry& q = now[static_cast<std::size_t>(j)];
        s.neighbours.push_back({q.pose().pose().position().x(), q.pose().pose().position().y(),
                                q.twist().twist().linear().x(), q.twist().twist().linear().y(),
                                tc.agents[static_cast<std::size_t>(j)].radius_m});
      }
      ActRequest rq;
      policy::to_wire(s, static_cast<std::uint32_t>(a.id), "", rq);
      ActReply rep;
      if (!client.call(rq, rep, a.timeout_s)) {
        throw Error(fmt::format("the policy server did not answer step {}", step));
      }
      Twist t;
      if (policy::refused(static_cast<policy::Status>(rep.error_code()))) {
        spdlog::warn("robot {} step {}: request refused: {} (stopping in place)", a.id, step, rep.error_message());
      } else {
        t.linear().x(rep.speed_mps());
        t.angular().z(rep.dheading_rad() / kDt);
      }
      if (!cmd.write(t)) throw Error("cannot publish " + cmd_topic(a.id));
    }
    return 0;
  });
}

void run_world(const RobotsArgs& a, int domain) {
  if (a.policy.rfind("ckpt:", 0) != 0 || a.policy.size() == 5) throw UsageError("--policy must be ckpt:FILE");
  const std::string ckpt = a.policy.substr(5);
  if (!fs::exists(ckpt)) throw InputError(ckpt + " does not exist");
  const sim::TestCase tc = robot_case(a.scenario);
  const int n = static_cast<int>(tc.agents.size());
  ensure_writable_dir(a.svg_dir);
  std::atomic<bool>& stop = install_stop_handlers();
  // Secured: every process's credentials are checked here first, so a missing robot identity fails now, naming
  // its file, not as a robot that never connects.
  std::vector<std::string> sec_args;
  if (a.secure.enabled()) {
    std::vector<std::string> ids;
    for (int k = 0; k < n; ++k) ids.push_back(robot_identity(k));
    if (!a.external_server) ids.push_back("policy-server");
    for (const auto& id : ids) {
      std::string msg;
      for (const auto& p : security::check_identity(security::identity_files(a.secure.dir, id))) msg += "\n  " + p;
      if (!msg.empty()) throw InputError("--secure " + a.secure.dir + ": identity '" + id + "' would not start:" + msg);
    }
    a.secure.apply("robots-world");
    sec_args = {"--secure", a.secure.absolute_dir()};
  }
  const fs::path self = fs::read_symlink("/proc/self/exe");
  std::vector<std::unique_ptr<Subprocess>> procs;
  const std::string d = std::to_string(domain);
  if (!a.external_server) {
    std::vector<std::string> args = {find_sibling_exe("casrl-policy-server"), "--checkpoint", ckpt, "--domain", d};
    args.insert(args.end(), sec_args.begin(), sec_args.end());
    procs.push_back(std::make_unique<Subprocess>(args, fs::path(a.svg_dir) / "robots-server.log"));
  }
  for (int k = 0; k < n; ++k) {
    std::vector<std::string> args = {self.string(), "robots",    "--role",  "robot",    "--id",
                                     std::to_string(k), "--scenario", a.scenario, "--domain", d,
                                     "--timeout",       fmt::format("{}", a.timeout_s),
                                     "--connect-timeout", fmt::format("{}", a.connect_timeout_s)};
    args.insert(args.end(), sec_args.begin(), sec_args.end());
    procs.push_back(std::make_unique<Subprocess>(args, fs::path(a.svg_dir) / fmt::format("robots-robot{}.log", k)));
  }
  auto stop_all = [&] {
    for (auto& p : procs) p->signal(SIGTERM);
    for (auto& p : procs) p->wait(10);
    for (auto& p : procs) p->stop(1);
  };
  try {
    TeardownDeadline teardown("casrl robots (world)");
    transport::Participant p({domain}, "casrl-robots-world");
    RemoteRobots robots(p, n, a.timeout_s, stop);
    TeardownArm arm_teardown(teardown);
    report_errors_now([&] {
      if (!robots.wait_connected(a.connect_timeout_s)) {
        throw Error(fmt::format("the robot processes did not connect within {:.0f} s (see robots-*.log)",
                                a.connect_timeout_s));
      }
      spdlog::info("{} robots connected on DDS domain {}; running {}", n, domain, a.scenario);
      eval::Trajectory traj;
      const eval::CaseRecord rec = eval::run_case(tc, robots, eval::Protocol::kTable1, &traj);
      eval::SvgOptions so;
      so.title = robot_title(a.scenario, a.policy);
      const fs::path path =
          fs::path(a.svg_dir) / fmt::format("robots_{}_{}.svg", a.scenario, policy_file_label(a.policy));
      write_file_atomic(path, eval::render_case_svg(traj, rec, so));
      fmt::print("{} with {} robot processes under {}: {} after {} steps ({:.1f} s); drawing {}\n", a.scenario, n,
                 a.policy, rec.outcome(), rec.steps, rec.steps * kDt, path.string());
    });
  } catch (...) {
    stop_all();
    throw;
  }
  stop_all();
}

}  // namespace

void add_robots_command(CLI::App& app) {
  auto a = std::make_shared<RobotsArgs>();
  CLI::App* sub = app.add_subcommand(
      "robots", "Run a robot scenario (swap2x2 | random4 | circle4) as one process per robot + a world, over DDS");
  sub->add_option("--scenario", a->scenario, "swap2x2 | random4 | circle4")->capture_default_str();
  sub->add_option("--policy", a->policy, "ckpt:FILE (served by a casrl-policy-server this command starts)");
  sub->add_option("--svg", a->svg_dir, "Output folder (SVG drawing, process logs)")->capture_default_str();
  sub->add_option("--domain", a->domain, "DDS domain (default $CASRL_DOMAIN, else 0)");
  sub->add_flag("--external-server", a->external_server, "Use a policy server already running on the domain");
  sub->add_option("--timeout", a->timeout_s, "Seconds to wait for a robot or the server per step")->capture_default_str();
  sub->add_option("--connect-timeout", a->connect_timeout_s,
                  "Seconds for the robots, the world and the policy server to find each other over DDS")
      ->check(CLI::Range(1.0, 3600.0))
      ->capture_default_str();
  sub->add_option("--role", a->role, "world (default) | robot (started by the world)");
  sub->add_option("--id", a->id, "Robot index (--role robot)");
  a->secure.add(*sub);
  sub->callback([a] {
    const int domain = transport::resolve_domain(a->domain);
    if (a->role == "robot") {
      run_robot(*a, domain);
    } else if (a->role == "world") {
      run_world(*a, domain);
    } else {
      throw UsageError("--role must be world or robot");
    }
  });
}

}  // namespace casrl::cli
