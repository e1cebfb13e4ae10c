// Energy accounting (spec §8, D11): AC/MAC arithmetic against hand counts, the DNN of the same widths against a
// hand count and against the gtr_dnn_wide actor's weight matrices, spike collection through SnnPolicy, rates in
// [0, 1], finite positive energies on real test cases (random actor and a 2-update checkpoint).
#include <catch2/catch.hpp>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "config/config.h"
#include "core/error.h"
#include "core/rng.h"
#include "eval/harness.h"
#include "rl/energy.h"
#include "rl/trainer.h"
#include "sim/testcases.h"
#include "snn/net.h"

namespace fs = std::filesystem;
namespace rl = casrl::rl;
namespace snn = casrl::snn;
using Approx = Catch::Detail::Approx;

namespace {

snn::ActorConfig small_cfg() {
  snn::ActorConfig c;
  c.emb = 4;
  c.heads = 2;
  c.head_dim = 3;  // I = 6
  c.mlp_hidden = 5;
  c.atf = 3;
  c.host_hidden = 2;
  c.fc2 = 4;
  c.n_actions = 11;
  c.T = 3;
  return c;
}

rl::SpikeTotals known_totals() {
  const std::vector<std::pair<const char*, std::int64_t>> counts{
      {"emb", 10}, {"kv", 20}, {"q", 7},   {"att", 30}, {"a1", 6},  {"g1r", 12}, {"g1z", 1}, {"g1h", 3},  {"o1", 9},
      {"m1", 8},   {"m2", 4},  {"g2r", 5}, {"g2z", 2},  {"g2h", 1}, {"o2", 11},  {"atf", 3}, {"host", 2}, {"fc2", 5}};
  std::vector<snn::LayerSpikes> s;
  for (const auto& [name, n] : counts) {
    snn::LayerSpikes l;
    l.layer = name;
    l.count = n;
    l.slots = 100;
    s.push_back(l);
  }
  rl::SpikeTotals t;
  t.add(s, {2, 3});  // two decisions, n = 2 and 3: positions 5, pairs 3 + 6 = 9
  return t;
}

double row_ops(const std::vector<rl::OpRow>& rows, const std::string& prefix) {
  for (const auto& r : rows) {
    if (r.name.rfind(prefix, 0) == 0) return r.ops;
  }
  FAIL("no row " << prefix);
  return 0;
}

fs::path testcase_dir() { return fs::path(CASRL_SHARED_DIR) / "data" / "testcases"; }

rl::EpisodeRunner table1_runner() {
  return [](const casrl::sim::TestCase& tc, casrl::sim::Policy& p) { casrl::eval::run_case(tc, p, casrl::eval::Protocol::kTable1); };
}

void check_run(const rl::SpikeTotals& t, const snn::ActorConfig& cfg, int n_agents) {
  REQUIRE(t.decisions > 0);
  // Every decision sees the N-1 others.
  CHECK(t.positions == t.decisions * (n_agents - 1));
  CHECK(t.pairs == t.decisions * (n_agents - 1) * n_agents / 2);
  const rl::EnergyReport r = rl::energy_report(cfg, t);
  for (const auto& l : r.rates) {
    INFO(l.layer);
    CHECK(l.slots > 0);
    CHECK(l.rate() >= 0.0);
    CHECK(l.rate() <= 1.0);
  }
  // The attention map fires on every causal pair at every step (spec 6.3).
  CHECK(t.layer("att").rate() == Approx(1.0));
  CHECK(t.layer("att").slots == static_cast<std::int64_t>(cfg.T) * cfg.heads * t.pairs);
  CHECK(t.layer("emb").slots == static_cast<std::int64_t>(cfg.T) * cfg.emb * t.positions);
  CHECK(t.layer("fc2").slots == static_cast<std::int64_t>(cfg.T) * cfg.fc2 * t.decisions);
  CHECK(std::isfinite(r.snn_pj_per_decision()));
  CHECK(std::isfinite(r.dnn_pj_per_decision()));
  CHECK(r.snn_pj_per_decision() > 0);
  CHECK(r.dnn_pj_per_decision() > 0);
  CHECK(r.ratio() > 0);
  const std::string text = rl::format_energy_report(r, "test");
  CHECK(text.find("57 %") != std::string::npos);
  CHECK(text.find("not reproducible") != std::string::npos);
}

}  // namespace

TEST_CASE("SNN AC/MAC counts match a hand count", "[energy]") {
  const snn::ActorConfig cfg = small_cfg();
  const rl::SpikeTotals t = known_totals();
  REQUIRE(t.decisions == 2);
  REQUIRE(t.positions == 5);
  REQUIRE(t.pairs == 9);
  const rl::EnergyReport r = rl::energy_report(cfg, t);
  // T = 3, E = 4, I = 6, Dh = 3, M = 5, A = 3, O = 2, F = 4, K = 11.
  CHECK(row_ops(r.snn, "embed") == Approx(420));    // MAC 3 * 5 * 7 * 4
  CHECK(row_ops(r.snn, "kv") == Approx(120));       // emb 10 * 2I
  CHECK(row_ops(r.snn, "q ") == Approx(60));        // emb 10 * I
  CHECK(row_ops(r.snn, "Q.K^T") == Approx(12.6));   // q 7 * pairs/positions 9/5
  CHECK(row_ops(r.snn, "S_A.V") == Approx(90));     // att 30 * Dh
  CHECK(row_ops(r.snn, "proj") == Approx(360));     // MAC 3 * 5 * 6 * 4
  CHECK(row_ops(r.snn, "gate1   W") == Approx(72));   // a1 6 * 3E
  CHECK(row_ops(r.snn, "gate1   U_r") == Approx(80)); // emb 10 * 2E
  CHECK(row_ops(r.snn, "gate1   U_g") == Approx(40)); // min(12, 10) * E
  CHECK(row_ops(r.snn, "mlp1") == Approx(45));      // o1 9 * M
  CHECK(row_ops(r.snn, "mlp2") == Approx(32));      // m1 8 * E
  CHECK(row_ops(r.snn, "gate2   W") == Approx(48));   // m2 4 * 3E
  CHECK(row_ops(r.snn, "gate2   U_r") == Approx(72)); // o1 9 * 2E
  CHECK(row_ops(r.snn, "gate2   U_g") == Approx(20)); // min(5, 9) * E
  CHECK(row_ops(r.snn, "atf") == Approx(33));       // o2 11 * A
  CHECK(row_ops(r.snn, "host") == Approx(48));      // MAC 3 * 2 * 4 * 2
  CHECK(row_ops(r.snn, "fc2") == Approx(20));       // (host 2 + atf 3) * F
  CHECK(row_ops(r.snn, "out") == Approx(264));      // MAC 3 * 2 * 4 * 11
  CHECK(r.snn_ac == Approx(744.6));
  CHECK(r.snn_mac == Approx(1092));
  CHECK(r.snn_pj() == Approx(0.9 * 744.6 + 4.6 * 1092));
  CHECK(r.snn_pj_per_decision() == Approx((0.9 * 744.6 + 4.6 * 1092) / 2));
  for (const auto& row : r.snn) {
    const bool real_input = row.name.rfind("embed", 0) == 0 || row.name.rfind("proj", 0) == 0 ||
                            row.name.rfind("host", 0) == 0 || row.name.rfind("out", 0) == 0;
    INFO(row.name);
    CHECK(row.mac == real_input);
  }
  // Costs are parameters.
  const rl::EnergyReport r2 = rl::energy_report(cfg, t, rl::EnergyCosts{1.0, 2.0});
  CHECK(r2.snn_pj() == Approx(744.6 + 2 * 1092));
  CHECK(r2.dnn_pj() == Approx(2 * 2056));
}

TEST_CASE("DNN of the same widths matches a hand count and the gtr_dnn_wide weights", "[energy]") {
  const snn::ActorConfig cfg = small_cfg();
  const rl::EnergyReport r = rl::energy_report(cfg, known_totals());
  // P = 5, pairs = 9, D = 2: embed 140, kv 240, q 120, QK 54, AV 54, proj 120, gate1 480, mlp 100 + 100,
  // gate2 480, fc1 24, fc2 (4+3)*4*2 = 56, out 88.
  CHECK(row_ops(r.dnn, "embed") == Approx(140));
  CHECK(row_ops(r.dnn, "kv") == Approx(240));
  CHECK(row_ops(r.dnn, "Q.K^T") == Approx(54));
  CHECK(row_ops(r.dnn, "A.V") == Approx(54));
  CHECK(row_ops(r.dnn, "gate2") == Approx(480));
  CHECK(row_ops(r.dnn, "fc1") == Approx(24));
  CHECK(row_ops(r.dnn, "fc2") == Approx(56));
  CHECK(r.dnn_mac == Approx(2056));
  CHECK(r.dnn_pj_per_decision() == Approx(4.6 * 2056 / 2));
  CHECK(r.ratio() == Approx((0.9 * 744.6 + 4.6 * 1092) / (4.6 * 2056)));
  for (const auto& row : r.dnn) CHECK(row.mac);

  // One decision with n = 1 runs every DNN weight matrix exactly once (+ I for Q.K^T and I for A.V on one pair):
  // the MAC count is the number of weight entries of the gtr_dnn_wide actor built at these widths.
  rl::SpikeTotals one;
  std::vector<snn::LayerSpikes> s;
  for (const auto& name : rl::energy_layers()) s.push_back({name, 0, 1});
  one.add(s, {1});
  const rl::EnergyReport r1 = rl::energy_report(cfg, one);
  const auto dnn = snn::make_actor<float>("gtr_dnn_wide", cfg);
  double weights = 0;
  for (const auto& p : dnn->params().all()) {
    if (p.shape.size() == 2) weights += static_cast<double>(p.size());
  }
  CHECK(r1.dnn_mac - 2.0 * cfg.inner() == Approx(weights));
}

TEST_CASE("spike collection through SnnPolicy on two test cases", "[energy]") {
  const snn::ActorConfig cfg = small_cfg();
  auto actor = snn::make_actor<float>("spikegtr_atf", cfg);
  casrl::SplitMix64 rng = casrl::make_stream(7, {1, 2});
  actor->init(rng);
  actor->params_changed();

  // The counting adapter gives the fast path's logits and accumulates every call.
  snn::Batch<float> b;
  const float host[8] = {1.0f, 0.2f, 1.0f, 0.5f, 2.0f, -0.3f, 1.2f, 0.4f};
  std::vector<float> rows(4 * 7);
  for (std::size_t i = 0; i < rows.size(); ++i) rows[i] = 0.1f * static_cast<float>(i % 11) - 0.4f;
  b.add(host, 3, rows.data());
  b.add(host + 4, 1, rows.data() + 3 * 7);
  rl::SpikeCountingActor counting(*actor);
  std::vector<float> fast, counted;
  actor->act_logits(b, fast);
  counting.act_logits(b, counted);
  counting.act_logits(b, counted);
  REQUIRE(fast.size() == counted.size());
  for (std::size_t i = 0; i < fast.size(); ++i) CHECK(counted[i] == Approx(fast[i]).margin(1e-5));
  CHECK(counting.totals().decisions == 4);
  CHECK(counting.totals().positions == 8);
  CHECK(counting.totals().pairs == 2 * (6 + 1));

  const auto cases = casrl::sim::load_test_cases(casrl::sim::test_case_path(testcase_dir(), 4));
  const rl::SpikeTotals t = rl::collect_spikes(*actor, cases, 2, table1_runner());
  check_run(t, cfg, 4);
}

TEST_CASE("non-spiking and other spiking encoders are refused", "[energy]") {
  CHECK_NOTHROW(rl::require_energy_encoder("spikegtr_atf"));
  CHECK_THROWS_AS(rl::require_energy_encoder("gtr_dnn"), casrl::UsageError);
  CHECK_THROWS_AS(rl::require_energy_encoder("gtr_dnn_wide"), casrl::UsageError);
  CHECK_THROWS_AS(rl::require_energy_encoder("spike_lstm"), casrl::UsageError);
  const snn::ActorConfig cfg = small_cfg();
  auto dnn = snn::make_actor<float>("gtr_dnn", cfg);
  const auto cases = casrl::sim::load_test_cases(casrl::sim::test_case_path(testcase_dir(), 2));
  CHECK_THROWS_AS(rl::collect_spikes(*dnn, cases, 1, table1_runner()), casrl::UsageError);
  rl::SpikeTotals empty;
  CHECK_THROWS_AS(rl::energy_report(cfg, empty), casrl::Error);
}

TEST_CASE("a 2-update tiny checkpoint gives finite positive energies", "[energy][train]") {
  const fs::path dir = fs::temp_directory_path() / ("casrl_energy_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  casrl::config::TrainConfig c = casrl::config::preset("tiny");
  c.set_threads(1);
  c.set_checkpoint_every(0);
  rl::TrainOptions o;
  o.run_dir = dir;
  o.updates = 2;
  o.progress = false;
  rl::Trainer(c, o).run();
  rl::LoadedActor loaded = rl::load_actor(dir / rl::Trainer::kCheckpointName);
  CHECK(loaded.update == 2);
  const snn::ActorConfig cfg = casrl::config::actor_config(loaded.config);
  const auto cases = casrl::sim::load_test_cases(casrl::sim::test_case_path(testcase_dir(), 3));
  const rl::SpikeTotals t = rl::collect_spikes(*loaded.actor, cases, 2, table1_runner());
  check_run(t, cfg, 3);
  fs::remove_all(dir);
}
