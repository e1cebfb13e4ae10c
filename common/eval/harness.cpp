#include "eval/harness.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <thread>

#include "core/error.h"
#include "core/progress.h"
#include "sim/baseline_policies.h"

namespace casrl::eval {

Protocol parse_protocol(const std::string& s) {
  if (s == "table1") return Protocol::kTable1;
  if (s == "paper-casrl") return Protocol::kPaperCasrl;
  throw UsageError("unknown protocol '" + s + "' (expected table1 or paper-casrl)");
}

const char* to_string(Protocol p) { return p == Protocol::kTable1 ? "table1" : "paper-casrl"; }

sim::WorldConfig world_config(Protocol p) {
  sim::WorldConfig cfg;
  cfg.dt_s = 0.2;
  cfg.goal_threshold_m = 0.2;
  cfg.max_time_ratio = p == Protocol::kTable1 ? 10.0 : 5.0;
  cfg.end_when_all_agents_done = true;
  return cfg;
}

PolicyFactory policy_factory(const std::string& spec) {
  if (spec == "orca") return [] { return sim::make_orca_policy(); };
  if (spec == "noncoop") return [] { return std::make_unique<sim::NonCooperativePolicy>(); };
  if (spec == "static") return [] { return std::make_unique<sim::StaticPolicy>(); };
  if (spec.rfind("ckpt:", 0) == 0) {
    throw UsageError("policy '" + spec + "': learned checkpoints are not available in this build yet");
  }
  throw UsageError("unknown policy '" + spec + "' (expected orca, noncoop, static or ckpt:PATH)");
}

CaseRecord run_case(const sim::TestCase& tc, sim::Policy& policy, Protocol protocol, Trajectory* traj) {
  sim::World world(world_config(protocol));
  world.reset(tc.agents);
  policy.reset(world);
  const int n = world.num_agents();
  std::vector<sim::Policy*> pol(static_cast<std::size_t>(n), &policy);
  sim::Stepper stepper;
  if (traj != nullptr) {
    traj->agents = tc.agents;
    traj->x.assign(1, std::vector<double>(static_cast<std::size_t>(n)));
    traj->y.assign(1, std::vector<double>(static_cast<std::size_t>(n)));
    traj->collision_step.assign(static_cast<std::size_t>(n), -1);
    traj->goal_step.assign(static_cast<std::size_t>(n), -1);
    for (int i = 0; i < n; ++i) {
      traj->x[0][static_cast<std::size_t>(i)] = world.agent(i).px;
      traj->y[0][static_cast<std::size_t>(i)] = world.agent(i).py;
    }
  }
  // The time budget bounds every episode; the cap only guards against a policy that never moves time on.
  double max_budget = 0;
  for (const sim::Agent& a : world.agents()) max_budget = std::max(max_budget, a.time_remaining_s);
  const auto max_steps = static_cast<int>(std::ceil(max_budget / world.config().dt_s)) + 2;
  // Per agent: the step of its last translation and the step it became done (for the frozen count).
  std::vector<std::int64_t> last_move(static_cast<std::size_t>(n), 0), done_step(static_cast<std::size_t>(n), -1);
  std::vector<double> last_x(static_cast<std::size_t>(n)), last_y(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    last_x[static_cast<std::size_t>(i)] = world.agent(i).px;
    last_y[static_cast<std::size_t>(i)] = world.agent(i).py;
  }
  bool over = false;
  while (!over && world.steps() < max_steps) {
    over = stepper.step(world, pol, 0.0);
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      const sim::Agent& a = world.agent(i);
      if (done_step[k] >= 0) continue;
      if (a.px != last_x[k] || a.py != last_y[k]) {
        last_move[k] = world.steps();
        last_x[k] = a.px;
        last_y[k] = a.py;
      }
      if (a.done) done_step[k] = world.steps();
    }
    if (traj != nullptr) {
      auto& xs = traj->x.emplace_back(static_cast<std::size_t>(n));
      auto& ys = traj->y.emplace_back(static_cast<std::size_t>(n));
      for (int i = 0; i < n; ++i) {
        const sim::Agent& a = world.agent(i);
        xs[static_cast<std::size_t>(i)] = a.px;
        ys[static_cast<std::size_t>(i)] = a.py;
        const int s = static_cast<int>(world.steps());
        if (a.in_collision && traj->collision_step[static_cast<std::size_t>(i)] < 0) {
          traj->collision_step[static_cast<std::size_t>(i)] = s;
        }
        if (a.at_goal && traj->goal_step[static_cast<std::size_t>(i)] < 0) traj->goal_step[static_cast<std::size_t>(i)] = s;
      }
    }
  }
  CaseRecord r;
  r.case_index = tc.index;
  r.steps = static_cast<int>(world.steps());
  r.all_at_goal = true;
  for (const sim::Agent& a : world.agents()) {
    const auto k = static_cast<std::size_t>(a.id);
    if (!a.in_collision && !a.at_goal) {
      ++r.stuck_agents;
      const std::int64_t end = done_step[k] >= 0 ? done_step[k] : world.steps();
      if (static_cast<double>(end - last_move[k]) * world.config().dt_s >= kFrozenWindowS) ++r.frozen_agents;
    }
    r.collision = r.collision || a.in_collision;
    r.all_at_goal = r.all_at_goal && a.at_goal;
    r.any_stuck = r.any_stuck || (!a.in_collision && !a.at_goal);
    r.time_to_goal_s.push_back(a.t_s);
    r.extra_time_to_goal_s.push_back(a.t_s - a.straight_line_time_s);
  }
  return r;
}

std::vector<CaseRecord> run_cases(const std::vector<sim::TestCase>& cases, const PolicyFactory& factory,
                                  const EvalOptions& opt) {
  std::vector<CaseRecord> out(cases.size());
  const int hw = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
  const int threads = std::clamp(opt.threads > 0 ? opt.threads : hw, 1, static_cast<int>(std::max<std::size_t>(1, cases.size())));
  std::atomic<std::size_t> next{0};
  std::mutex mu;
  Progress progress(opt.progress_label, static_cast<std::int64_t>(cases.size()), "cases");
  int failures = 0;
  // Policies are built up front so that a failing factory (bad checkpoint) throws here, not in a thread.
  std::vector<std::unique_ptr<sim::Policy>> policies;
  for (int t = 0; t < threads; ++t) policies.push_back(factory());
  auto worker = [&](sim::Policy* policy) {
    while (true) {
      const std::size_t i = next.fetch_add(1);
      if (i >= cases.size()) break;
      out[i] = run_case(cases[i], *policy, opt.protocol);
      if (opt.show_progress) {
        std::lock_guard<std::mutex> lock(mu);
        failures += (out[i].collision || out[i].any_stuck) ? 1 : 0;
        progress.tick(1, "failed cases " + std::to_string(failures));
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker, policies[static_cast<std::size_t>(t)].get());
  worker(policies[0].get());
  for (auto& t : pool) t.join();
  if (opt.show_progress) progress.finish("failed cases " + std::to_string(failures));
  return out;
}

}  // namespace casrl::eval
