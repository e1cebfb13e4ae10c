#include <catch2/catch.hpp>

#include <filesystem>
#include <string>
#include <utility>

#include "config/checkpoint.h"
#include "config/config.h"
#include "snn/config.h"
#include "core/error.h"
#include "core/fs.h"

namespace cfg = casrl::config;
using Catch::Matchers::Contains;

namespace {

std::string usage_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const casrl::UsageError& e) {
    return e.what();
  }
  FAIL("expected a UsageError");
  return "";
}

}  // namespace

TEST_CASE("config: every preset validates", "[config]") {
  for (const auto& name : cfg::preset_names()) {
    INFO(name);
    const auto c = cfg::preset(name);
    CHECK(c.preset() == name);
    CHECK_NOTHROW(cfg::validate(c));
  }
  CHECK_THAT(usage_message([] { cfg::preset("gpu"); }),
             Contains("gpu") && Contains("paper, cpu, cpu-wide, cpu-wide-tune, cpu-wide-greedy, tiny"));
  CHECK(cfg::preset_choices() == "paper | cpu | cpu-wide | cpu-wide-tune | cpu-wide-greedy | tiny");
}

TEST_CASE("config: cpu-wide is the cpu recipe at twice the widths, its learning rate dropped at 7380", "[config]") {
  const auto cpu = cfg::preset("cpu");
  const auto wide = cfg::preset("cpu-wide");
  const auto &a = wide.actor(), &ca = cpu.actor();
  CHECK((a.emb() == 2 * ca.emb() && a.head_dim() == 2 * ca.head_dim() && a.mlp_hidden() == 2 * ca.mlp_hidden() &&
         a.atf() == 2 * ca.atf() && a.fc2() == 2 * ca.fc2()));
  CHECK((a.heads() == ca.heads() && a.host_hidden() == ca.host_hidden() && a.time_steps() == ca.time_steps()));
  const auto &c = wide.critic(), &cc = cpu.critic();
  CHECK((c.emb() == 2 * cc.emb() && c.head_dim() == 2 * cc.head_dim() && c.mlp_hidden() == 2 * cc.mlp_hidden() &&
         c.fc1() == 2 * cc.fc1() && c.fc2() == 2 * cc.fc2() && c.heads() == cc.heads()));
  const auto& lr = wide.ppo().lr();
  REQUIRE(lr.size() == 3);
  CHECK((lr[2].from_update() == 7380 && lr[2].value() == 2e-5));
  // Everything else (reward, scenario mix, curriculum, PPO) is cpu's.
  auto same = wide;
  same.set_preset("cpu");
  *same.mutable_actor() = cpu.actor();
  *same.mutable_critic() = cpu.critic();
  *same.mutable_ppo()->mutable_lr() = cpu.ppo().lr();
  same.set_checkpoint_every(cpu.checkpoint_every());
  CHECK(same.SerializeAsString() == cpu.SerializeAsString());
}

TEST_CASE("config: cpu-wide-tune is cpu-wide at lr 4e-6 throughout, with N drawn per agent-step", "[config]") {
  const auto wide = cfg::preset("cpu-wide");
  const auto tune = cfg::preset("cpu-wide-tune");
  REQUIRE(tune.ppo().lr().size() == 1);
  CHECK((tune.ppo().lr(0).from_update() == 0 && tune.ppo().lr(0).value() == 4e-6));
  CHECK(tune.scenario().agent_count_exponent() == 1.0);
  CHECK(wide.scenario().agent_count_exponent() == 0.0);
  auto same = tune;
  same.set_preset("cpu-wide");
  *same.mutable_ppo()->mutable_lr() = wide.ppo().lr();
  same.mutable_scenario()->set_agent_count_exponent(wide.scenario().agent_count_exponent());
  CHECK(same.SerializeAsString() == wide.SerializeAsString());
}

TEST_CASE("config: cpu-wide-greedy is cpu-wide-tune at lr 2e-5 with 30 % greedy-learning scenarios", "[config]") {
  const auto tune = cfg::preset("cpu-wide-tune");
  const auto greedy = cfg::preset("cpu-wide-greedy");
  REQUIRE(greedy.ppo().lr().size() == 1);
  CHECK((greedy.ppo().lr(0).from_update() == 0 && greedy.ppo().lr(0).value() == 2e-5));
  CHECK(greedy.scenario().greedy_learning_share() == 0.3);
  CHECK(tune.scenario().greedy_learning_share() == 0.0);
  CHECK(cfg::preset("paper").scenario().greedy_learning_share() == 0.0);
  auto same = greedy;
  same.set_preset("cpu-wide-tune");
  *same.mutable_ppo()->mutable_lr() = tune.ppo().lr();
  same.mutable_scenario()->set_greedy_learning_share(0.0);
  CHECK(same.SerializeAsString() == tune.SerializeAsString());
  // The share reaches the scenario generator the rollouts use.
  CHECK(cfg::scenario_config(greedy, 10).greedy_learning_share == 0.3);
  CHECK(cfg::scenario_config(tune, 10).greedy_learning_share == 0.0);
}

TEST_CASE("config: paper preset matches spec 6.5 and 7.1", "[config]") {
  const auto c = cfg::preset("paper");
  const auto& a = c.actor();
  CHECK(a.encoder() == "spikegtr_atf");
  CHECK((a.emb() == 512 && a.heads() == 8 && a.head_dim() == 128 && a.mlp_hidden() == 512 && a.atf() == 512 &&
         a.host_hidden() == 32 && a.fc2() == 256 && a.time_steps() == 3));
  CHECK_FALSE(a.freeze_spike_mlp());
  CHECK(a.gate_bias() == 2.0);
  const auto& k = c.critic();
  CHECK(k.kind() == "gtr_mean");
  CHECK((k.emb() == 512 && k.heads() == 8 && k.head_dim() == 128 && k.mlp_hidden() == 512 && k.fc1() == 256 &&
         k.fc2() == 128));
  const auto& p = c.ppo();
  CHECK(p.num_envs() == 16);
  CHECK(p.t_train() == 32);
  CHECK(p.memory_size() == 1024);
  CHECK(p.minibatch_size() == 0);
  CHECK(p.epochs() == 10);
  CHECK(p.gamma() == 0.99);
  CHECK(p.gae_lambda() == 0.95);
  CHECK(p.clip() == 0.2);
  CHECK(p.value_coef() == 1.0);
  CHECK_FALSE(p.has_entropy_coef());
  REQUIRE(p.entropy_size() == 1);
  CHECK(cfg::schedule_at(p.entropy(), 0) == 0.02);
  CHECK(p.max_grad_norm() == 0.5);
  CHECK(p.adam_beta1() == 0.9);
  CHECK(p.adam_beta2() == 0.999);
  CHECK(p.adam_eps() == 1e-8);
  const auto& s = c.scenario();
  CHECK(s.family() == "mixed");
  CHECK(s.min_agents() == 2);
  CHECK(s.p_swap() == 0.15);
  CHECK(s.p_circle() == 0.15);
  CHECK(s.agent_count_exponent() == 0.0);  // N uniform per scenario
  CHECK((s.min_speed_mps() == 0.5 && s.max_speed_mps() == 2.0));
  CHECK((s.min_radius_m() == 0.2 && s.max_radius_m() == 0.8));
  CHECK(s.random_heading());
  CHECK((s.mix().noncooperative() == 0.05 && s.mix().learning() == 0.9 && s.mix().static_agents() == 0.05));
  CHECK(c.world().dt_s() == 0.2);
  CHECK(c.world().max_time_ratio() == 2.5);
  CHECK(c.world().omega_c() == 0.5);
  CHECK(c.updates() == 50000);
  CHECK(c.seed() == 1);
  CHECK(c.checkpoint_every() == 1000);

  // Conversions carry the numbers over.
  const auto ac = cfg::actor_config(c);
  CHECK((ac.emb == 512 && ac.inner() == 1024 && ac.T == 3 && ac.n_actions == 11));
  const auto cc = cfg::critic_config(c);
  CHECK((cc.fc1 == 256 && cc.fc2 == 128));
  const auto sc = cfg::scenario_config(c, 4);
  CHECK(sc.max_agents == 4);
  CHECK(sc.family == casrl::sim::ScenarioFamily::kMixed);
  CHECK(sc.mix.static_ == 0.05);
  const auto wc = cfg::world_config(c);
  CHECK(wc.dt_s == 0.2);
  CHECK(wc.omega_c == 0.5);
  CHECK_FALSE(wc.end_when_all_agents_done);
}

TEST_CASE("config: schedules: learning rate, omega_g and curriculum", "[config]") {
  const auto c = cfg::preset("paper");
  const auto& lr = c.ppo().lr();
  CHECK(cfg::schedule_at(lr, 0) == 2e-4);
  CHECK(cfg::schedule_at(lr, 4999) == 2e-4);
  CHECK(cfg::schedule_at(lr, 5000) == 1e-4);
  CHECK(cfg::schedule_at(lr, 9999) == 1e-4);
  CHECK(cfg::schedule_at(lr, 10000) == 5e-5);
  CHECK(cfg::schedule_at(lr, 19999) == 5e-5);
  CHECK(cfg::schedule_at(lr, 20000) == 2e-5);
  CHECK(cfg::schedule_at(lr, 25000) == 2e-5);
  CHECK(cfg::schedule_at(lr, 49999) == 2e-5);
  const auto& wg = c.ppo().omega_g();
  CHECK(cfg::schedule_at(wg, 0) == 0.2);
  CHECK(cfg::schedule_at(wg, 1) == 0.2);
  CHECK(cfg::schedule_at(wg, 199) == 0.2);
  CHECK(cfg::schedule_at(wg, 200) == 0.08);
  CHECK(cfg::schedule_at(wg, 30000) == 0.08);
  CHECK(cfg::max_agents_at(c, 0) == 4);
  CHECK(cfg::max_agents_at(c, 24999) == 4);
  CHECK(cfg::max_agents_at(c, 25000) == 10);
  const auto cpu = cfg::preset("cpu");
  CHECK(cfg::schedule_at(cpu.ppo().lr(), 2999) == 3e-4);
  CHECK(cfg::schedule_at(cpu.ppo().lr(), 3000) == 1e-4);
  CHECK(cfg::max_agents_at(cpu, 4999) == 4);
  CHECK(cfg::max_agents_at(cpu, 5000) == 10);
  const auto tiny = cfg::preset("tiny");
  CHECK(cfg::max_agents_at(tiny, 59) == 2);
  CHECK(cfg::schedule_at(tiny.ppo().lr(), 59) == 1e-3);
  google::protobuf::RepeatedPtrField<cfg::ScheduleStep> empty;
  CHECK_THROWS_AS(cfg::schedule_at(empty, 0), casrl::UsageError);
}

TEST_CASE("config: the entropy coefficient is a schedule, and a single entropy_coef is a one-step one", "[config]") {
  const auto annealed = cfg::compose("cpu", "", {"ppo.entropy=0:0.02,19539:0.005"});
  CHECK(cfg::schedule_at(annealed.ppo().entropy(), 19538) == 0.02);
  CHECK(cfg::schedule_at(annealed.ppo().entropy(), 19539) == 0.005);
  // --set ppo.entropy_coef=X (what older commands wrote) replaces the whole schedule, 0 included.
  for (const char* o : {"ppo.entropy_coef=0", "ppo.entropy_coef=0.01"}) {
    const auto c = cfg::compose("cpu", "", {"ppo.entropy=0:0.02,100:0.005", o});
    INFO(o);
    CHECK_FALSE(c.ppo().has_entropy_coef());
    REQUIRE(c.ppo().entropy_size() == 1);
    CHECK(c.ppo().entropy(0).value() == std::stod(std::string(o).substr(17)));
  }
  // The same in a file layered on the preset.
  auto merged = cfg::preset("cpu");
  cfg::merge_text(merged, "ppo { entropy_coef: 0.01 }", "old.txt");
  REQUIRE(merged.ppo().entropy_size() == 1);
  CHECK(merged.ppo().entropy(0).value() == 0.01);
  CHECK_FALSE(merged.ppo().has_entropy_coef());
  cfg::merge_text(merged, "ppo { entropy { from_update: 0 value: 0.03 } entropy { from_update: 50 value: 0 } }", "new.txt");
  CHECK(merged.ppo().entropy_size() == 2);
  // One layer giving both is ambiguous.
  CHECK_THROWS_WITH(cfg::parse_text("ppo { entropy_coef: 0.01 entropy { from_update: 0 value: 0.02 } }", "both.txt"),
                    Catch::Contains("both.txt: sets both ppo.entropy_coef and ppo.entropy"));
  // The preset's constant 0.02 and an explicit one-step schedule are the same method.
  CHECK(cfg::config_hash(cfg::compose("cpu", "", {"ppo.entropy=0:0.02"})) == cfg::config_hash(cfg::preset("cpu")));
  CHECK(cfg::config_hash(cfg::compose("cpu", "", {"ppo.entropy_coef=0.02"})) == cfg::config_hash(cfg::preset("cpu")));
  CHECK(cfg::config_hash(annealed) != cfg::config_hash(cfg::preset("cpu")));
}

TEST_CASE("config: text files parse, merge onto a preset, and report positions", "[config]") {
  const std::string text = R"(# a run file
preset: "cpu"
ppo {
  epochs: 4
  minibatch_size: 0
  lr { from_update: 0 value: 5e-4 }
  lr { from_update: 100 value: 1e-4 }
}
actor { freeze_spike_mlp: false emb: 32 }
curriculum { from_update: 0 max_agents: 3 }
)";
  const auto parsed = cfg::parse_text(text, "run.txt");
  CHECK(parsed.ppo().epochs() == 4);
  CHECK(parsed.ppo().lr_size() == 2);

  auto base = cfg::preset("cpu");
  base.mutable_actor()->set_freeze_spike_mlp(true);
  base.mutable_ppo()->set_minibatch_size(256);
  cfg::merge_text(base, text, "run.txt");
  CHECK(base.ppo().epochs() == 4);
  CHECK(base.ppo().num_envs() == 16);  // untouched preset value
  CHECK(base.actor().emb() == 32);
  CHECK(base.actor().heads() == 4);
  CHECK_FALSE(base.actor().freeze_spike_mlp());  // a default value in the file still overrides
  CHECK(base.ppo().minibatch_size() == 0);
  REQUIRE(base.ppo().lr_size() == 2);  // replaced, not appended
  CHECK(base.ppo().lr(1).value() == 1e-4);
  REQUIRE(base.curriculum_size() == 1);
  CHECK(base.curriculum(0).max_agents() == 3);
  CHECK(base.ppo().omega_g_size() == 2);  // not in the file: kept
  CHECK_NOTHROW(cfg::validate(base));

  // Unknown field: file, line and column, and the field name.
  const auto unknown = usage_message([] { cfg::parse_text("seed: 3\nppo {\n  epoch: 4\n}\n", "bad.txt"); });
  CHECK_THAT(unknown, Contains("bad.txt:3:") && Contains("epoch"));
  const auto badval = usage_message([] { cfg::parse_text("ppo { epochs: \"many\" }", "v.txt"); });
  CHECK_THAT(badval, Contains("v.txt:1:"));
  const auto range = usage_message([] { cfg::parse_text("\n\nppo { epochs: 99999999999 }", "r.txt"); });
  CHECK_THAT(range, Contains("r.txt:3:"));
  // A merge error leaves the base unchanged.
  auto keep = cfg::preset("tiny");
  CHECK_THROWS_AS(cfg::merge_text(keep, "ppo { epochs: 3 }\nbogus: 1\n", "m.txt"), casrl::UsageError);
  CHECK(keep.ppo().epochs() == 4);

  // Files: missing is an input error; a written file loads.
  const auto dir = std::filesystem::temp_directory_path() / "casrl_config_test";
  std::filesystem::create_directories(dir);
  CHECK_THROWS_AS(cfg::load_file((dir / "missing.txt").string()), casrl::InputError);
  casrl::write_file_atomic(dir / "run.txt", text);
  CHECK(cfg::load_file((dir / "run.txt").string()).actor().emb() == 32);
  auto merged = cfg::preset("paper");
  cfg::merge_file(merged, (dir / "run.txt").string());
  CHECK(merged.actor().emb() == 32);
  CHECK(merged.actor().heads() == 8);
}

TEST_CASE("config: to_text round-trips every field, defaults included", "[config]") {
  for (const auto& name : cfg::preset_names()) {
    const auto c = cfg::preset(name);
    const std::string text = cfg::to_text(c);
    CHECK_THAT(text, Contains("minibatch_size: 0"));
    CHECK_THAT(text, Contains("lr { from_update: 0 value:"));
    const auto back = cfg::parse_text(text, name);
    CHECK(back.SerializeAsString() == c.SerializeAsString());
    // Loaded over a different preset, the saved text reproduces the original exactly.
    auto other = cfg::preset(name == "paper" ? "tiny" : "paper");
    cfg::merge_text(other, text, name);
    CHECK(other.SerializeAsString() == c.SerializeAsString());
  }
}

TEST_CASE("config: overrides walk dotted keys", "[config]") {
  auto c = cfg::preset("cpu");
  cfg::apply_override(c, "ppo.epochs=4");
  CHECK(c.ppo().epochs() == 4);
  cfg::apply_override(c, "actor.encoder=atf_only");
  CHECK(c.actor().encoder() == "atf_only");
  cfg::apply_override(c, "ppo.lr=0:3e-4,2000:1e-4");
  REQUIRE(c.ppo().lr_size() == 2);
  CHECK(c.ppo().lr(0).from_update() == 0);
  CHECK(c.ppo().lr(0).value() == 3e-4);
  CHECK(c.ppo().lr(1).from_update() == 2000);
  CHECK(c.ppo().lr(1).value() == 1e-4);
  cfg::apply_override(c, "curriculum=0:4,3000:10");
  REQUIRE(c.curriculum_size() == 2);
  CHECK(c.curriculum(1).max_agents() == 10);
  cfg::apply_override(c, "actor.freeze_spike_mlp=true");
  CHECK(c.actor().freeze_spike_mlp());
  cfg::apply_override(c, " seed = 42 ");
  CHECK(c.seed() == 42);
  cfg::apply_override(c, "ppo.gamma=0.98");
  CHECK(c.ppo().gamma() == 0.98);
  cfg::apply_override(c, "scenario.mix={learning: 1 static_agents: 0}");
  CHECK(c.scenario().mix().learning() == 1.0);
  CHECK(c.scenario().mix().static_agents() == 0.0);
  CHECK(c.scenario().mix().noncooperative() == 0.05);

  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "ppo.epoch=4"); }),
             Contains("unknown configuration key 'ppo.epoch'"));
  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "ppo.epochs.x=4"); }),
             Contains("unknown configuration key 'ppo.epochs.x'"));
  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "ppo.epochs=four"); }),
             Contains("ppo.epochs") && Contains("four"));
  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "ppo.epochs=99999999999"); }), Contains("ppo.epochs"));
  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "ppo.gamma=nan"); }), Contains("ppo.gamma"));
  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "seed=-1"); }), Contains("seed"));
  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "ppo.lr=0:1e-4,100"); }), Contains("ppo.lr"));
  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "actor.freeze_spike_mlp=maybe"); }),
             Contains("actor.freeze_spike_mlp"));
  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "ppo=3"); }), Contains("ppo"));
  CHECK_THAT(usage_message([&] { cfg::apply_override(c, "epochs"); }), Contains("key=value"));
  // A failed override changes nothing.
  const auto before = c.SerializeAsString();
  CHECK_THROWS(cfg::apply_override(c, "curriculum=0:4,x:10"));
  CHECK(c.SerializeAsString() == before);
}

TEST_CASE("config: validation names the key", "[config]") {
  auto check = [](const std::string& override_text, const std::string& expected) {
    auto c = cfg::preset("tiny");
    cfg::apply_override(c, override_text);
    INFO(override_text);
    CHECK_THAT(usage_message([&] { cfg::validate(c); }), Contains(expected));
  };
  check("ppo.gamma=1.5", "ppo.gamma = 1.5 is out of range (0, 1]");
  check("ppo.gamma=0", "ppo.gamma = 0 is out of range (0, 1]");
  check("ppo.gae_lambda=-0.1", "ppo.gae_lambda");
  check("ppo.clip=0", "ppo.clip");
  check("ppo.memory_size=0", "ppo.memory_size");
  check("ppo.num_envs=0", "ppo.num_envs");
  check("ppo.t_train=0", "ppo.t_train");
  check("ppo.epochs=0", "ppo.epochs");
  check("actor.emb=0", "actor.emb");
  check("critic.fc2=-3", "critic.fc2");
  check("ppo.lr=0:0", "ppo.lr[0].value");
  check("ppo.lr=10:1e-4", "ppo.lr[0].from_update = 10 must be 0");
  check("ppo.lr=0:1e-4,0:2e-4", "ppo.lr[1].from_update");
  check("ppo.lr=", "ppo.lr is empty");
  check("ppo.omega_g=", "ppo.omega_g is empty");
  check("ppo.entropy=", "ppo.entropy is empty");
  check("ppo.entropy=0:0.02,100:-1", "ppo.entropy[1].value");
  check("ppo.entropy_coef=-0.5", "ppo.entropy[0].value");
  check("curriculum=0:1", "curriculum[0].max_agents");
  check("curriculum=", "curriculum is empty");
  check("scenario.min_agents=1", "scenario.min_agents");
  check("scenario.p_swap=1.2", "scenario.p_swap");
  check("scenario.mix.learning=-1", "scenario.mix.learning");
  check("scenario.mix.greedy=1.5", "scenario.mix.greedy");
  check("scenario.greedy_learning_share=-0.1", "scenario.greedy_learning_share");
  check("scenario.family=zigzag", "scenario.family");
  check("scenario.agent_count_exponent=5", "scenario.agent_count_exponent = 5 is out of range [-4, 4]");
  check("actor.encoder=nope", "actor.encoder = 'nope'");
  check("critic.kind=nope", "critic.kind");
  check("world.dt_s=0", "world.dt_s");
  check("scenario.max_speed_mps=0.1", "scenario.max_speed_mps = 0.1 must be >= scenario.min_speed_mps = 0.5");
  check("threads=0", "threads");
  // Non-finite numbers can come from a file.
  auto c = cfg::preset("tiny");
  cfg::merge_text(c, "ppo { clip: inf }", "x.txt");
  CHECK_THAT(usage_message([&] { cfg::validate(c); }), Contains("ppo.clip") && Contains("finite"));
}

TEST_CASE("config: config hash ignores bookkeeping fields only", "[config]") {
  const auto c = cfg::preset("cpu");
  const auto h = cfg::config_hash(c);
  CHECK(h == cfg::config_hash(cfg::preset("cpu")));
  auto d = c;
  d.set_updates(7);
  d.set_checkpoint_every(3);
  d.set_threads(1);
  d.set_eval_episodes(0);
  d.set_eval_every(9);
  CHECK(cfg::config_hash(d) == h);
  d.mutable_ppo()->set_epochs(3);
  CHECK(cfg::config_hash(d) != h);
  CHECK(cfg::config_hash(cfg::preset("paper")) != h);
  CHECK(cfg::hash_string(0x1234).size() == 16);
}

TEST_CASE("config: method_difference names the changed keys of the method and nothing else", "[config]") {
  const auto c = cfg::preset("cpu");
  auto d = c;
  d.set_updates(100000);
  d.set_threads(1);
  CHECK(cfg::method_difference(c, d).empty());  // run length and threads are not the method
  cfg::apply_override(d, "ppo.lr=0:3e-4,3000:1e-4,7380:2e-5,17800:1e-5");
  cfg::apply_override(d, "ppo.epochs=4");
  const std::string diff = cfg::method_difference(c, d);
  CHECK_THAT(diff, Contains("ppo.lr") && Contains("ppo.epochs") && Contains("10") && Contains("4"));
  CHECK_THAT(diff, !Contains("threads") && !Contains("updates"));
  CHECK(diff.find('\n') == std::string::npos);  // one log line
}

TEST_CASE("config: the cpu presets build the networks the committed 64- and 128-wide models were trained with",
          "[config]") {
  // The presets take their widths from snn::actor_preset / critic_preset; the models pin what those must be.
  const auto models = std::filesystem::path(CASRL_SOURCE_DIR) / "models";
  // (models/casrl-cpu.ckpt's whole method is pinned by model_regression_test.)
  for (const auto& [preset, file] :
       {std::pair{"cpu", "casrl-cpu-64wide.ckpt"}, std::pair{"cpu-wide", "casrl-cpu-wide-8800.ckpt"}}) {
    INFO(preset << " / " << file);
    const auto ck = cfg::read_checkpoint(models / file);
    const auto p = cfg::preset(preset);
    CHECK(ck.config().actor().SerializeAsString() == p.actor().SerializeAsString());
    CHECK(ck.config().critic().SerializeAsString() == p.critic().SerializeAsString());
  }
}
