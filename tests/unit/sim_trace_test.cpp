// Golden step-by-step episodes from the reference Python environment (shared/fixtures/SIM_TRACE.md):
// positions, headings, velocities, flags, rewards and agent 0's observation must match bit for bit.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <numbers>
#include <string>

#include "../support/csv_table.h"
#include "sim/baseline_policies.h"
#include "sim/observation.h"
#include "sim/testcases.h"
#include "sim/world.h"

using casrl::testing::CsvTable;
namespace sim = casrl::sim;

namespace {

const std::string kShared = CASRL_SHARED_DIR;

const char* const kObsFields[7] = {"p_par", "p_orth", "v_par", "v_orth", "r_other", "r_comb", "dist"};

struct Mismatch {
  int count = 0;
  int compared = 0;
  double max_abs = 0;
  std::string first;
};

void compare(Mismatch& m, double expected, double actual, const std::string& what, bool angle = false) {
  ++m.compared;
  double diff = std::abs(expected - actual);
  if (angle) diff = std::min(diff, std::abs(diff - 2 * std::numbers::pi));
  // Bit-exact, except that -0 == +0.
  if (diff != 0.0 || std::isnan(actual) != std::isnan(expected)) {
    ++m.count;
    m.max_abs = std::max(m.max_abs, diff);
    if (m.first.empty()) { char buf[128]; std::snprintf(buf, sizeof buf, " expected %.17g got %.17g", expected, actual); m.first = what + buf; }
  }
}

void run_trace_file(const std::string& file) {
  const CsvTable t(kShared + "/fixtures/" + file);
  REQUIRE(t.size() > 0);
  std::map<int, std::vector<sim::TestCase>> sets;
  Mismatch m;
  int flag_mismatches = 0;
  std::size_t r = 0;
  int episodes = 0;
  while (r < t.size()) {
    const int episode = std::stoi(t.cell(r, "episode"));
    const int n = std::stoi(t.cell(r, "n_agents"));
    const int case_idx = std::stoi(t.cell(r, "case"));
    if (sets.count(n) == 0) sets[n] = sim::load_test_cases(sim::test_case_path(kShared + "/data/testcases", n));
    std::vector<sim::AgentSpec> specs = sets[n].at(static_cast<std::size_t>(case_idx)).agents;
    specs[0].learning = true;
    // Stage-1 training configuration.
    sim::WorldConfig cfg;
    cfg.max_time_ratio = 2.5;
    sim::World world(cfg);
    world.reset(specs);
    sim::NonCooperativePolicy noncoop;
    sim::StaticPolicy stat;
    std::vector<sim::Policy*> pol(static_cast<std::size_t>(n), &noncoop);
    const int kind = case_idx % 4;
    if (kind == 1) std::fill(pol.begin() + 1, pol.end(), &stat);
    if (kind == 3) pol[1] = &stat;
    ++episodes;
    int step = 0;
    while (r < t.size() && std::stoi(t.cell(r, "episode")) == episode) {
      REQUIRE(std::stoi(t.cell(r, "step")) == step);
      if (step > 0) {
        // Phase one from the old state, then commit.
        std::vector<sim::Action> actions(static_cast<std::size_t>(n));
        for (int i = 1; i < n; ++i) {
          if (world.agent(i).done) continue;
          const int id = i;
          pol[static_cast<std::size_t>(i)]->decide(world, std::span<const int>(&id, 1),
                                                   std::span<sim::Action>(&actions[static_cast<std::size_t>(i)], 1));
        }
        const int action_id = (7 * (step - 1) + 3 * case_idx) % 11;
        REQUIRE(std::stoi(t.cell(r, "action_id")) == action_id);
        actions[0] = sim::action_from_id(action_id, world.agent(0).pref_speed_mps);
        world.step(actions, 0.2);
      }
      sim::RawObservation raw;
      sim::observe(world, 0, 3, raw);
      for (int i = 0; i < n; ++i, ++r) {
        REQUIRE(std::stoi(t.cell(r, "agent")) == i);
        const sim::Agent& a = world.agent(i);
        const std::string where = "ep " + std::to_string(episode) + " step " + std::to_string(step) + " agent " +
                                  std::to_string(i) + " ";
        compare(m, t.num(r, "px"), a.px, where + "px");
        compare(m, t.num(r, "py"), a.py, where + "py");
        compare(m, t.num(r, "heading"), a.heading_rad, where + "heading", true);
        compare(m, t.num(r, "vx"), a.vx, where + "vx");
        compare(m, t.num(r, "vy"), a.vy, where + "vy");
        compare(m, t.num(r, "goal_x"), a.gx, where + "goal_x");
        compare(m, t.num(r, "goal_y"), a.gy, where + "goal_y");
        compare(m, t.num(r, "dist_to_goal"), a.dist_to_goal_m, where + "dist_to_goal");
        compare(m, t.num(r, "heading_ego_frame"), a.heading_ego_rad, where + "heading_ego_frame", true);
        compare(m, t.num(r, "time_remaining"), a.time_remaining_s, where + "time_remaining");
        compare(m, t.num(r, "agent_t"), a.t_s, where + "agent_t");
        if (step > 0) {
          compare(m, t.num(r, "reward"), world.rewards()[static_cast<std::size_t>(i)], where + "reward");
          if (!t.cell(r, "act_speed").empty()) {
            compare(m, t.num(r, "act_speed"), a.last_action.speed_mps, where + "act_speed");
            compare(m, t.num(r, "act_dheading"), a.last_action.dheading_rad, where + "act_dheading");
          } else {
            CHECK_FALSE(a.moved_last_step);
          }
        }
        const bool flags_ok = (t.cell(r, "is_at_goal") == "1") == a.at_goal &&
                              (t.cell(r, "in_collision") == "1") == a.in_collision &&
                              (t.cell(r, "ran_out_of_time") == "1") == a.timed_out &&
                              (t.cell(r, "is_done") == "1") == a.done &&
                              (t.cell(r, "was_at_goal_already") == "1") == a.was_at_goal_already &&
                              (t.cell(r, "was_in_collision_already") == "1") == a.was_in_collision_already;
        if (!flags_ok) {
          ++flag_mismatches;
          UNSCOPED_INFO("flags differ at " << where);
        }
        if (step > 0) {
          CHECK((t.cell(r, "game_over") == "1") == world.game_over());
        }
        if (i != 0) continue;
        // Agent 0's raw observation, training input and evaluation input.
        compare(m, t.num(r, "obs_is_learning"), raw.is_learning, where + "obs_is_learning");
        compare(m, t.num(r, "obs_num_other_agents"), raw.num_others, where + "obs_num_other_agents");
        const char* host_names[4] = {"dist_to_goal", "heading_ego_frame", "pref_speed", "radius"};
        for (int k = 0; k < 4; ++k) {
          compare(m, t.num(r, std::string("obs_") + host_names[k]), raw.host[k], where + host_names[k], k == 1);
        }
        // casrl keeps only the observed rows; the reference pads the rest with its padding row.
        for (int k = 0; k < 3; ++k) {
          for (int f = 0; f < 7; ++f) {
            const std::string col = "obs_o" + std::to_string(k) + "_" + kObsFields[f];
            const double ours = k < raw.num_others ? raw.others[static_cast<std::size_t>(k * 7 + f)] : sim::kPadRow[f];
            compare(m, t.num(r, col), ours, where + col);
          }
        }
        for (auto prec : {sim::NormPrecision::kTrain, sim::NormPrecision::kEval}) {
          const std::string pre = prec == sim::NormPrecision::kTrain ? "nn_" : "nneval_";
          sim::NetInput in, pad;
          sim::normalize(raw, prec, in);
          sim::RawObservation pad_raw;
          pad_raw.num_others = 1;
          pad_raw.others.assign(sim::kPadRow, sim::kPadRow + 7);
          sim::normalize(pad_raw, prec, pad);
          for (int k = 0; k < 4; ++k) {
            compare(m, t.num(r, pre + "host_" + host_names[k]), static_cast<double>(in.host[k]),
                    where + pre + host_names[k]);
          }
          compare(m, t.num(r, pre + "n"), in.n, where + pre + "n");
          for (int k = 0; k < 3; ++k) {
            for (int f = 0; f < 7; ++f) {
              const std::string col = pre + "o" + std::to_string(k) + "_" + kObsFields[f];
              const float ours = k < in.n ? in.others[static_cast<std::size_t>(k * 7 + f)]
                                          : pad.others[static_cast<std::size_t>(f)];
              compare(m, t.num(r, col), static_cast<double>(ours), where + col);
            }
          }
        }
      }
      ++step;
    }
  }
  INFO(file << ": " << episodes << " episodes, " << m.compared << " values, " << m.count
            << " not bit-exact (max |diff| " << m.max_abs << "); first: " << m.first);
  CHECK(flag_mismatches == 0);
  CHECK(m.count == 0);
}

}  // namespace

TEST_CASE("simulator reproduces the reference training episodes bit for bit", "[sim][golden]") {
  run_trace_file("sim_trace.csv");
}

TEST_CASE("simulator reproduces arrival, clipped reward and hitting a frozen agent", "[sim][golden]") {
  run_trace_file("sim_trace_extra.csv");
}
