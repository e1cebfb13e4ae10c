#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "core/fs.h"
#include "core/rng.h"
#include "snn/actor.h"
#include "snn/critic.h"
#include "snn/params.h"

using casrl::snn::Actor;
using casrl::snn::Critic;
using casrl::snn::ParamSet;

namespace {

std::filesystem::path tmp_file(const char* name) { return std::filesystem::temp_directory_path() / name; }

}  // namespace

TEST_CASE("snn: parameter files round-trip actor and critic", "[snn][params]") {
  const auto acfg = casrl::snn::actor_preset("cpu");
  const auto ccfg = casrl::snn::critic_preset("cpu");
  Actor<float> a(acfg);
  Critic<float> c(ccfg);
  casrl::SplitMix64 rng(3);
  a.init(rng);
  c.init(rng);
  const auto path = tmp_file("casrl_snn_params_roundtrip.bin");
  casrl::snn::save_params<float>(path, {&a.params(), &c.params()});
  Actor<float> a2(acfg);
  Critic<float> c2(ccfg);
  casrl::snn::load_params<float>(path, {&a2.params(), &c2.params()});
  for (std::size_t i = 0; i < a.params().size(); ++i) CHECK(a.params()[i].value == a2.params()[i].value);
  for (std::size_t i = 0; i < c.params().size(); ++i) CHECK(c.params()[i].value == c2.params()[i].value);
  // Loading into double converts; loading only the actor from a combined file works.
  Actor<double> ad(acfg);
  casrl::snn::load_params<double>(path, {&ad.params()});
  CHECK(ad.params()[0].value[3] == static_cast<double>(a.params()[0].value[3]));
  std::filesystem::remove(path);
}

TEST_CASE("snn: loading a wrong-shape, corrupt or truncated parameter file fails clearly", "[snn][params]") {
  const auto acfg = casrl::snn::actor_preset("cpu");
  Actor<float> a(acfg);
  casrl::SplitMix64 rng(4);
  a.init(rng);
  const auto path = tmp_file("casrl_snn_params_bad.bin");
  casrl::snn::save_params<float>(path, {&a.params()});

  auto wider = acfg;
  wider.atf += 1;
  Actor<float> w(wider);
  CHECK_THROWS_WITH(casrl::snn::load_params<float>(path, {&w.params()}),
                    Catch::Contains("actor.atf.weight") && Catch::Contains("shape"));
  Critic<float> c(casrl::snn::critic_preset("cpu"));
  CHECK_THROWS_WITH(casrl::snn::load_params<float>(path, {&c.params()}), Catch::Contains("missing tensor"));

  std::string data = casrl::read_file(path);
  std::string bad = data;
  bad[bad.size() / 2] = static_cast<char>(bad[bad.size() / 2] ^ 0x10);
  casrl::write_file_atomic(path, bad);
  CHECK_THROWS_WITH(casrl::snn::load_params<float>(path, {&a.params()}), Catch::Contains("checksum"));
  casrl::write_file_atomic(path, data.substr(0, data.size() - 100));
  CHECK_THROWS_AS(casrl::snn::load_params<float>(path, {&a.params()}), casrl::InputError);
  casrl::write_file_atomic(path, "garbage");
  CHECK_THROWS_WITH(casrl::snn::load_params<float>(path, {&a.params()}), Catch::Contains("not a casrl parameter file"));
  std::filesystem::remove(path);
  CHECK_THROWS_AS(casrl::snn::load_params<float>(path, {&a.params()}), casrl::InputError);
}
