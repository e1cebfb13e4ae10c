#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

#include "core/error.h"
#include "core/fs.h"
#include "core/rng.h"
#include "snn/actor.h"
#include "snn/critic.h"
#include "snn/fast_actor.h"
#include "snn/fixture.h"
#include "snn/params.h"
#include "snn/ppo.h"

namespace {

const std::filesystem::path kFixture = std::filesystem::path(CASRL_SHARED_DIR) / "fixtures" / "casrl_small_seed1.json";

void require_pass(const casrl::snn::CheckReport& r) {
  for (const auto& l : r.lines) {
    INFO(l.name << " max_rel_err " << l.error << " (" << l.count << " values)");
    CHECK(l.pass);
  }
  REQUIRE(r.pass());
}

bool has_line(const casrl::snn::CheckReport& r, const std::string& prefix) {
  for (const auto& l : r.lines) {
    if (l.name.rfind(prefix, 0) == 0) return true;
  }
  return false;
}

}  // namespace

TEST_CASE("snn: shared fixture matches in double", "[snn][fixture]") {
  const auto r = casrl::snn::check_fixture<double>(kFixture, 1e-9);
  // Every group of the file is covered.
  for (const char* g :
       {"outputs.logits", "outputs.value", "outputs.spike_counts.att", "intermediates.t2.att", "intermediates.t0.o2",
        "grads.actor.enc.q.weight", "grads.actor.enc.mlp1.weight", "grads.critic.enc.ln1.weight",
        "grads.input.actor.other", "grads.input.critic.other", "ppo.grad_logits", "ppo.total"}) {
    INFO(g);
    CHECK(has_line(r, g));
  }
  CHECK(r.lines.size() >= 140);
  require_pass(r);
  // Summation order only: far below the 1e-9 gate.
  CHECK(r.worst()->error < 1e-12);
}

TEST_CASE("snn: shared fixture matches in float within 1e-5", "[snn][fixture]") {
  require_pass(casrl::snn::check_fixture<float>(kFixture, 1e-5));
}

TEST_CASE("snn: splitmix64 generator reproduces the fixture's explicit weights bit for bit", "[snn][fixture]") {
  const auto j = nlohmann::json::parse(casrl::read_file(kFixture));
  const auto cfg = casrl::snn::fixture_config(kFixture);
  casrl::snn::Actor<double> actor(cfg.actor);
  casrl::snn::Critic<double> critic(cfg.critic);
  casrl::SplitMix64 rng(j["generator"]["param_seed"].get<std::uint64_t>());
  std::size_t checked = 0;
  for (const auto& jn : j["param_order"]) {
    const auto name = jn.get<std::string>();
    auto& set = name.rfind("actor.", 0) == 0 ? actor.params() : critic.params();
    auto& p = set.at(name);
    const auto& b = j["generator"]["init"][name];
    casrl::snn::fill_uniform(p, rng, b[0].get<double>(), b[1].get<double>());
    const auto& ref = j["params"][name]["data"];
    REQUIRE(ref.size() == p.size());
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.value[i] != ref[i].get<double>()) FAIL(name << "[" << i << "] differs");
    }
    checked += p.size();
  }
  CHECK(checked == actor.params().count() + critic.params().count());
  CHECK(actor.params().count() == j["n_params"]["actor"].get<std::size_t>());
  CHECK(critic.params().count() == j["n_params"]["critic"].get<std::size_t>());
}

TEST_CASE("snn: fixture with regenerated weights (explicit_params false) checks grad summaries", "[snn][fixture]") {
  // Turn the shared file into a full-size-style file: drop params, replace grads by summaries.
  auto j = nlohmann::json::parse(casrl::read_file(kFixture));
  j["explicit_params"] = false;
  j.erase("params");
  nlohmann::json summ;
  for (const auto& jn : j["param_order"]) {
    const auto name = jn.get<std::string>();
    const auto& g = j["grads"][name];
    double sum = 0, sum_abs = 0, l2 = 0, mx = 0;
    for (const auto& v : g["data"]) {
      const double d = v.get<double>();
      sum += d;
      sum_abs += std::abs(d);
      l2 += d * d;
      mx = std::max(mx, std::abs(d));
    }
    summ[name] = {{"shape", g["shape"]},
                  {"sum", sum},
                  {"sum_abs", sum_abs},
                  {"l2", std::sqrt(l2)},
                  {"max_abs", mx},
                  {"sample_index", {0, g["data"].size() - 1}},
                  {"sample_value", {g["data"][0], g["data"][g["data"].size() - 1]}}};
    j["grads"].erase(name);
  }
  j["grad_summaries"] = summ;
  const auto tmp = std::filesystem::temp_directory_path() / "casrl_snn_fixture_regen.json";
  casrl::write_file_atomic(tmp, j.dump());
  const auto r = casrl::snn::check_fixture<double>(tmp, 1e-9);
  CHECK(has_line(r, "grad_summaries.actor.enc.kv.weight"));
  require_pass(r);

  // A corrupted summary fails the check (not an exception).
  j["grad_summaries"]["actor.out.bias"]["l2"] = 123.0;
  casrl::write_file_atomic(tmp, j.dump());
  CHECK_FALSE(casrl::snn::check_fixture<double>(tmp, 1e-9).pass());
  std::filesystem::remove(tmp);
}

TEST_CASE("snn: bad fixture files give InputError naming file and key", "[snn][fixture]") {
  const auto dir = std::filesystem::temp_directory_path();
  CHECK_THROWS_AS(casrl::snn::check_fixture<double>(dir / "does_not_exist.json", 1e-9), casrl::InputError);
  const auto bad = dir / "casrl_snn_bad.json";
  casrl::write_file_atomic(bad, "{ not json");
  CHECK_THROWS_WITH(casrl::snn::check_fixture<double>(bad, 1e-9),
                    Catch::Contains("bad JSON") && Catch::Contains(bad.string()));
  auto j = nlohmann::json::parse(casrl::read_file(kFixture));
  j["outputs"].erase("logits");
  casrl::write_file_atomic(bad, j.dump());
  CHECK_THROWS_WITH(casrl::snn::check_fixture<double>(bad, 1e-9), Catch::Contains("outputs.logits"));
  j = nlohmann::json::parse(casrl::read_file(kFixture));
  j["params"]["actor.atf.weight"]["shape"] = {3, 3};
  casrl::write_file_atomic(bad, j.dump());
  CHECK_THROWS_AS(casrl::snn::check_fixture<double>(bad, 1e-9), casrl::InputError);
  std::filesystem::remove(bad);
}

TEST_CASE("snn: fast path reproduces the fixture's probabilities in float", "[snn][fixture][fast]") {
  const auto j = nlohmann::json::parse(casrl::read_file(kFixture));
  const auto cfg = casrl::snn::fixture_config(kFixture);
  casrl::snn::Actor<float> actor(cfg.actor);
  for (auto& p : actor.params().all()) {
    const auto& d = j["params"][p.name]["data"];
    for (std::size_t i = 0; i < p.size(); ++i) p.value[i] = static_cast<float>(d[i].get<double>());
  }
  std::vector<float> host, other;
  std::vector<int> lengths;
  for (const auto& v : j["inputs"]["host"]["data"]) host.push_back(static_cast<float>(v.get<double>()));
  for (const auto& v : j["inputs"]["other"]["data"]) other.push_back(static_cast<float>(v.get<double>()));
  for (const auto& v : j["inputs"]["lengths"]["data"]) lengths.push_back(v.get<int>());
  const auto batch = casrl::snn::Batch<float>::from_padded(j["inputs"]["host"]["shape"][0].get<int>(),
                                                            j["inputs"]["other"]["shape"][1].get<int>(), host, other,
                                                            lengths);
  casrl::snn::FastActor fast(cfg.actor, casrl::snn::FastActor::Mode::kSparse);
  fast.load(actor.params());
  std::vector<float> pf, logits;
  fast.probs(batch, pf);
  actor.forward(batch, logits);
  const auto pt = casrl::snn::softmax(logits, cfg.actor.n_actions);
  const auto& ref = j["outputs"]["probs"]["data"];
  REQUIRE(pf.size() == ref.size());
  for (std::size_t i = 0; i < pf.size(); ++i) {
    CHECK(std::abs(pf[i] - pt[i]) <= 1e-6F);
    CHECK(std::abs(static_cast<double>(pf[i]) - ref[i].get<double>()) <= 1e-6);
  }
  const int K = cfg.actor.n_actions;
  for (int b = 0; b < batch.B; ++b)
    CHECK(casrl::snn::argmax(pf.data() + b * K, K) == casrl::snn::argmax(pt.data() + b * K, K));
}
