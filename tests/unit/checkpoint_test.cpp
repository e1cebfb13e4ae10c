#include <catch2/catch.hpp>
#include <sys/resource.h>

#include <csignal>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>

#include "config/checkpoint.h"
#include "config/config.h"
#include "core/error.h"
#include "core/fs.h"
#include "snn/net.h"

namespace cfg = casrl::config;
namespace fs = std::filesystem;
using Catch::Matchers::Contains;

namespace {

fs::path test_dir() {
  const auto d = fs::temp_directory_path() / "casrl_checkpoint_test";
  fs::create_directories(d);
  return d;
}

std::string input_message(const fs::path& p) {
  try {
    cfg::read_checkpoint(p);
  } catch (const casrl::InputError& e) {
    return e.what();
  }
  FAIL("expected an InputError reading " << p);
  return "";
}

struct Nets {
  std::unique_ptr<casrl::snn::ActorNet<float>> actor;
  std::unique_ptr<casrl::snn::ValueNet<float>> critic;
};

Nets make_nets(const cfg::TrainConfig& c, std::uint64_t seed) {
  Nets n{casrl::snn::make_actor<float>(c.actor().encoder(), cfg::actor_config(c)),
         casrl::snn::make_critic<float>(c.critic().kind(), cfg::critic_config(c))};
  casrl::SplitMix64 rng(seed);
  n.actor->init(rng);
  n.critic->init(rng);
  return n;
}

cfg::Checkpoint sample_checkpoint(const Nets& nets) {
  cfg::Checkpoint ck;
  *ck.mutable_config() = cfg::preset("tiny");
  ck.mutable_config()->set_seed(77);
  ck.set_update(40);
  cfg::pack_params(nets.actor->params(), ck.mutable_actor());
  cfg::pack_params(nets.critic->params(), ck.mutable_critic());
  ck.mutable_adam()->set_step(123);
  // Moments in the same layout as the parameters; odd values to check bit-exactness.
  for (const auto& p : nets.actor->params().all()) {
    std::vector<float> m(p.size(), 1e-30f), v(p.size(), -0.0f);
    if (!m.empty()) m[0] = std::numeric_limits<float>::denorm_min();
    if (!v.empty()) v[0] = std::numeric_limits<float>::max();
    cfg::fill_blob(*ck.mutable_adam()->add_m(), p.name, p.shape, m);
    cfg::fill_blob(*ck.mutable_adam()->add_v(), p.name, p.shape, v);
  }
  auto* s = ck.add_streams();
  s->set_name("scenario");
  s->set_state(0xdeadbeefcafef00dULL);
  s = ck.add_streams();
  s->set_name("actions");
  s->set_state(42);
  ck.mutable_stats()->set_samples(10240);
  ck.mutable_stats()->set_episodes(300);
  ck.mutable_stats()->set_goals(200);
  ck.mutable_stats()->set_collisions(90);
  ck.mutable_stats()->set_timeouts(10);
  ck.mutable_stats()->set_wall_time_s(12.5);
  ck.set_rollout_state(std::string("\0\1\2rollout", 10));
  ck.set_created_unix_s(1700000000);
  return ck;
}

}  // namespace

TEST_CASE("checkpoint: checkpoint round trip: config, parameters bit-exact, Adam, streams", "[checkpoint]") {
  const auto c = cfg::preset("tiny");
  auto nets = make_nets(c, 5);
  nets.actor->params()[0].value[0] = -0.0f;
  nets.actor->params()[0].value[1] = std::numeric_limits<float>::denorm_min();
  const auto ck = sample_checkpoint(nets);
  const auto path = test_dir() / "roundtrip.ckp";
  cfg::write_checkpoint(path, ck);
  const auto back = cfg::read_checkpoint(path);
  CHECK(back.schema_version() == cfg::kCheckpointSchemaVersion);
  CHECK(back.config().SerializeAsString() == ck.config().SerializeAsString());
  CHECK(cfg::config_hash(back.config()) == cfg::config_hash(ck.config()));
  CHECK(back.update() == 40);
  CHECK(back.adam().step() == 123);
  CHECK(back.adam().m_size() == ck.adam().m_size());
  CHECK(back.adam().v(0).data() == ck.adam().v(0).data());
  REQUIRE(back.streams_size() == 2);
  CHECK(back.streams(0).name() == "scenario");
  CHECK(back.streams(0).state() == 0xdeadbeefcafef00dULL);
  CHECK(back.stats().goals() == 200);
  CHECK(back.rollout_state() == ck.rollout_state());
  CHECK(back.created_unix_s() == 1700000000);

  auto fresh = make_nets(c, 999);  // different init
  cfg::unpack_params(back.actor(), fresh.actor->params(), "actor");
  cfg::unpack_params(back.critic(), fresh.critic->params(), "critic");
  for (std::size_t i = 0; i < nets.actor->params().size(); ++i) {
    const auto& a = nets.actor->params()[i].value;
    const auto& b = fresh.actor->params()[i].value;
    REQUIRE(a.size() == b.size());
    CHECK(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
  }
  for (std::size_t i = 0; i < nets.critic->params().size(); ++i) {
    CHECK(nets.critic->params()[i].value == fresh.critic->params()[i].value);
  }
  const auto m0 = cfg::blob_values(back.adam().m(0), "adam.m");
  CHECK(m0[0] == std::numeric_limits<float>::denorm_min());
  const auto v0 = cfg::blob_values(back.adam().v(0), "adam.v");
  CHECK(std::signbit(v0.back()));

  // Same state, same bytes.
  CHECK(cfg::encode_checkpoint(ck) == casrl::read_file(path));

  const std::string info = cfg::describe(back);
  CHECK_THAT(info, Contains("tiny") && Contains("spikegtr_atf") && Contains("gtr_mean") && Contains("E16") &&
                       Contains("update           40") && Contains("step 123") && Contains("scenario=") &&
                       Contains(cfg::hash_string(cfg::config_hash(ck.config()))) && Contains("2023-11-14"));
  CHECK_THAT(info, Contains(std::to_string(nets.actor->params().count())));
  CHECK_THAT(info, Contains("method           exactly preset tiny's"));
}

TEST_CASE("checkpoint: info names the preset whose method a checkpoint has, whatever its label", "[checkpoint]") {
  // A run started as --preset cpu with cpu-wide's widths and schedule is labelled cpu and has cpu-wide's method.
  auto c = cfg::preset("cpu");
  const auto wide = cfg::preset("cpu-wide");
  *c.mutable_actor() = wide.actor();
  *c.mutable_critic() = wide.critic();
  *c.mutable_ppo()->mutable_lr() = wide.ppo().lr();
  c.set_threads(1);
  c.set_seed(9);
  cfg::Checkpoint ck;
  *ck.mutable_config() = c;
  CHECK(cfg::preset_with_method(c) == "cpu-wide");
  CHECK_THAT(cfg::describe(ck), Contains("preset           cpu\n") && Contains("exactly preset cpu-wide's"));
  // One key more and it is no preset's.
  ck.mutable_config()->mutable_ppo()->set_epochs(4);
  CHECK(cfg::preset_with_method(ck.config()).empty());
  CHECK_THAT(cfg::describe(ck), Contains("method           no preset's"));
}

TEST_CASE("checkpoint: damaged checkpoints are rejected with clear messages", "[checkpoint]") {
  auto nets = make_nets(cfg::preset("tiny"), 1);
  const std::string good = cfg::encode_checkpoint(sample_checkpoint(nets));
  const auto dir = test_dir();
  const auto p = dir / "damaged.ckp";

  CHECK_THAT(input_message(dir / "does_not_exist.ckp"), Contains("does_not_exist.ckp") && Contains("no such file"));

  casrl::write_file_atomic(p, good.substr(0, good.size() - 5));
  CHECK_THAT(input_message(p), Contains("damaged.ckp") && Contains("truncated: expected " + std::to_string(good.size()) +
                                                                   " bytes, found " + std::to_string(good.size() - 5)));
  casrl::write_file_atomic(p, good.substr(0, 10));
  CHECK_THAT(input_message(p), Contains("truncated"));
  casrl::write_file_atomic(p, "");
  CHECK_THAT(input_message(p), Contains("truncated"));

  std::string flipped = good;
  flipped[good.size() / 2] = static_cast<char>(flipped[good.size() / 2] ^ 0x10);
  casrl::write_file_atomic(p, flipped);
  CHECK_THAT(input_message(p), Contains("damaged.ckp") && Contains("checksum mismatch"));

  std::string magic = good;
  magic[0] = 'X';
  casrl::write_file_atomic(p, magic);
  CHECK_THAT(input_message(p), Contains("bad magic"));
  casrl::write_file_atomic(p, "PK\3\4 not a checkpoint at all, just some bytes of a zip file");
  CHECK_THAT(input_message(p), Contains("bad magic"));

  casrl::write_file_atomic(p, good + "xx");
  CHECK_THAT(input_message(p), Contains("unexpected bytes"));

  // A well-formed envelope around bytes that are not a Checkpoint.
  {
    const std::string payload = "\xff\xff\xff\xff";
    std::string env(cfg::kCheckpointMagic, 8);
    auto put = [&env](std::uint64_t v, int n) {
      for (int i = 0; i < n; ++i) env.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
    };
    put(1, 4);
    put(payload.size(), 8);
    env += payload;
    put(casrl::snn::fnv1a64(payload.data(), payload.size()), 8);
    casrl::write_file_atomic(p, env);
    CHECK_THAT(input_message(p), Contains("does not parse"));
  }

  auto newer = sample_checkpoint(nets);
  newer.set_schema_version(cfg::kCheckpointSchemaVersion + 1);
  cfg::write_checkpoint(p, newer);
  CHECK_THAT(input_message(p), Contains("schema version 3") && Contains("newer"));
}

TEST_CASE("checkpoint: a schema-1 checkpoint's single entropy coefficient is read as a one-step schedule",
          "[checkpoint]") {
  auto nets = make_nets(cfg::preset("tiny"), 2);
  const auto p = test_dir() / "schema1.ckp";
  for (const double coef : {0.02, 0.0}) {
    auto old = sample_checkpoint(nets);
    old.set_schema_version(1);
    auto* ppo = old.mutable_config()->mutable_ppo();
    ppo->clear_entropy();
    // Schema 1 wrote `entropy_coef: X`, and nothing at all for 0 (proto3 does not store a default).
    if (coef != 0.0) ppo->set_entropy_coef(coef);
    cfg::write_checkpoint(p, old);
    const auto back = cfg::read_checkpoint(p);
    INFO("coefficient " << coef);
    CHECK_FALSE(back.config().ppo().has_entropy_coef());
    REQUIRE(back.config().ppo().entropy_size() == 1);
    CHECK(back.config().ppo().entropy(0).from_update() == 0);
    CHECK(back.config().ppo().entropy(0).value() == coef);
    CHECK_NOTHROW(cfg::validate(back.config()));
  }
  // Schema 2 stores the schedule as it is; an empty one stays empty (and fails validation by name).
  auto now = sample_checkpoint(nets);
  now.mutable_config()->mutable_ppo()->clear_entropy();
  cfg::write_checkpoint(p, now);
  const auto back = cfg::read_checkpoint(p);
  CHECK(back.config().ppo().entropy_size() == 0);
  CHECK_THROWS_WITH(cfg::validate(back.config()), Contains("ppo.entropy is empty"));
}

TEST_CASE("checkpoint: a failed checkpoint write leaves the previous file untouched", "[checkpoint]") {
  auto nets = make_nets(cfg::preset("tiny"), 2);
  const auto first = sample_checkpoint(nets);
  const auto path = test_dir() / "keep.ckp";
  cfg::write_checkpoint(path, first);
  const std::string before = casrl::read_file(path);

  auto second = first;
  second.set_update(60);
  second.set_rollout_state(std::string(1 << 20, 'r'));  // larger than the file-size limit below
  // Limit the file size for this process (works for root too); the write fails with EFBIG instead of a signal.
  rlimit old{};
  REQUIRE(getrlimit(RLIMIT_FSIZE, &old) == 0);
  auto* old_handler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit lim = old;
  lim.rlim_cur = static_cast<rlim_t>(before.size() + 4096);
  REQUIRE(setrlimit(RLIMIT_FSIZE, &lim) == 0);
  bool threw_output = false;
  try {
    cfg::write_checkpoint(path, second);
  } catch (const casrl::OutputError& e) {
    threw_output = true;
    CHECK_THAT(e.what(), Contains("keep.ckp"));
  }
  setrlimit(RLIMIT_FSIZE, &old);
  std::signal(SIGXFSZ, old_handler);
  CHECK(threw_output);
  CHECK(casrl::read_file(path) == before);
  CHECK(cfg::read_checkpoint(path).update() == 40);
  // No temporary files left behind.
  int others = 0;
  for (const auto& e : fs::directory_iterator(test_dir())) {
    if (e.path().filename().string().find("keep.ckp.tmp") != std::string::npos) ++others;
  }
  CHECK(others == 0);

  // A folder that does not exist: OutputError.
  CHECK_THROWS_AS(cfg::write_checkpoint(test_dir() / "no_such_dir" / "x.ckp", first), casrl::OutputError);
}

TEST_CASE("checkpoint: unpack_params checks names and shapes", "[checkpoint]") {
  const auto tiny = cfg::preset("tiny");
  auto nets = make_nets(tiny, 3);
  google::protobuf::RepeatedPtrField<cfg::TensorBlob> blobs;
  cfg::pack_params(nets.actor->params(), &blobs);
  REQUIRE(blobs.size() == static_cast<int>(nets.actor->params().size()));
  const std::string name = blobs[0].name();

  auto message = [&](const google::protobuf::RepeatedPtrField<cfg::TensorBlob>& b) {
    auto target = make_nets(tiny, 4);
    const auto snapshot = target.actor->params()[0].value;
    try {
      cfg::unpack_params(b, target.actor->params(), "ckpt.bin actor");
    } catch (const casrl::InputError& e) {
      CHECK(target.actor->params()[0].value == snapshot);  // unchanged on error
      return std::string(e.what());
    }
    FAIL("expected an InputError");
    return std::string();
  };

  auto wrong = blobs;
  const std::string expected_shape = casrl::snn::shape_string(nets.actor->params()[0].shape);
  wrong[0].set_shape(0, wrong[0].shape(0) + 1);
  const std::string got_shape =
      casrl::snn::shape_string(std::vector<int>(wrong[0].shape().begin(), wrong[0].shape().end()));
  CHECK_THAT(message(wrong), Contains("ckpt.bin actor") && Contains("'" + name + "'") && Contains(expected_shape) &&
                                 Contains(got_shape));

  auto missing = blobs;
  missing.erase(missing.begin());
  CHECK_THAT(message(missing), Contains("'" + name + "'") && Contains("missing"));

  auto extra = blobs;
  cfg::fill_blob(*extra.Add(), "bogus.weight", {2, 2}, std::vector<float>(4, 1.0f));
  CHECK_THAT(message(extra), Contains("bogus.weight"));

  auto short_data = blobs;
  short_data[1].mutable_data()->pop_back();
  CHECK_THAT(message(short_data), Contains(blobs[1].name()) && Contains("bytes"));

  // The critic's tensors are not the actor's.
  google::protobuf::RepeatedPtrField<cfg::TensorBlob> critic;
  cfg::pack_params(nets.critic->params(), &critic);
  CHECK_THAT(message(critic), Contains("ckpt.bin actor") && Contains("missing"));
}

TEST_CASE("checkpoint: averaging takes the element-wise mean of the weights and the newest one's other state",
          "[checkpoint]") {
  const auto tiny = cfg::preset("tiny");
  const auto a = make_nets(tiny, 11), b = make_nets(tiny, 12), c = make_nets(tiny, 13);
  cfg::Checkpoint ca = sample_checkpoint(a), cb = sample_checkpoint(b), cc = sample_checkpoint(c);
  ca.set_update(100);
  cb.set_update(300);  // the newest
  cc.set_update(200);
  cb.mutable_adam()->set_step(999);
  cb.mutable_stats()->set_samples(55555);
  const cfg::Checkpoint m = cfg::average_weights({ca, cb, cc}, {"a.ckpt", "b.ckpt", "c.ckpt"});
  CHECK(m.update() == 300);
  CHECK(m.adam().step() == 999);
  CHECK(m.stats().samples() == 55555);
  auto avg = make_nets(tiny, 14);
  cfg::unpack_params(m.actor(), avg.actor->params(), "mean actor");
  cfg::unpack_params(m.critic(), avg.critic->params(), "mean critic");
  for (std::size_t i = 0; i < avg.actor->params().size(); ++i) {
    const auto& p = avg.actor->params()[i];
    for (std::size_t k = 0; k < p.size(); ++k) {
      const double want = (static_cast<double>(a.actor->params()[i].value[k]) +
                           static_cast<double>(b.actor->params()[i].value[k]) +
                           static_cast<double>(c.actor->params()[i].value[k])) / 3.0;
      REQUIRE(p.value[k] == static_cast<float>(want));
    }
  }
  const auto& q = avg.critic->params()[0];
  CHECK(q.value[0] == static_cast<float>((static_cast<double>(a.critic->params()[0].value[0]) +
                                          static_cast<double>(b.critic->params()[0].value[0]) +
                                          static_cast<double>(c.critic->params()[0].value[0])) / 3.0));
  CHECK(q.value[0] != b.critic->params()[0].value[0]);
}

TEST_CASE("checkpoint: averaging refuses other networks and non-finite weights, naming the file and tensor",
          "[checkpoint]") {
  const auto tiny = cfg::preset("tiny");
  const cfg::Checkpoint good = sample_checkpoint(make_nets(tiny, 21));
  auto message = [](const std::vector<cfg::Checkpoint>& cks) {
    try {
      (void)cfg::average_weights(cks, {"one.ckpt", "two.ckpt"});
    } catch (const casrl::InputError& e) {
      return std::string(e.what());
    }
    FAIL("expected an InputError");
    return std::string();
  };
  cfg::Checkpoint reshaped = good;
  reshaped.mutable_actor(0)->set_shape(0, reshaped.actor(0).shape(0) + 1);
  CHECK_THAT(message({good, reshaped}), Contains("two.ckpt") && Contains(good.actor(0).name()));
  cfg::Checkpoint fewer = good;
  fewer.mutable_critic()->RemoveLast();
  CHECK_THAT(message({good, fewer}), Contains("two.ckpt") && Contains("critic tensors"));
  cfg::Checkpoint nan = good;
  auto values = cfg::blob_values(nan.actor(1), "x");
  values[0] = std::numeric_limits<float>::quiet_NaN();
  const std::vector<int> shape(nan.actor(1).shape().begin(), nan.actor(1).shape().end());
  cfg::fill_blob(*nan.mutable_actor(1), good.actor(1).name(), shape, values);
  CHECK_THAT(message({nan, good}), Contains("one.ckpt") && Contains("non-finite") && Contains(good.actor(1).name()));
}
