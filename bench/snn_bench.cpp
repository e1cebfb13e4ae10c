// Spiking actor / GTrMean critic benchmarks: decision latency (fast path), PPO step throughput, spike rates.
#include <benchmark/benchmark.h>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/memory.h"
#include "core/rng.h"
#include "rl/learner.h"
#include "snn/actor.h"
#include "snn/critic.h"
#include "snn/fast_actor.h"
#include "snn/blocks/spike_linear.h"
#include "snn/ppo.h"

namespace {

using namespace casrl::snn;

const char* preset_name(std::int64_t i) { return i == 0 ? "paper" : "cpu"; }

Batch<float> make_batch(casrl::SplitMix64& rng, int B, int min_n, int max_n) {
  Batch<float> b;
  for (int s = 0; s < B; ++s) {
    const auto slot = b.add(static_cast<int>(rng.uniform_int(min_n, max_n)));
    for (float& v : slot.host) v = static_cast<float>(rng.uniform(-1.0, 1.0));
    for (float& v : slot.other) v = static_cast<float>(rng.uniform(-1.5, 1.5));
  }
  return b;
}

// Batch 1 (or `B`) decision with the fast path: args = preset, other agents, batch size.
void BM_Decision(benchmark::State& state) {
  const auto cfg = actor_preset(preset_name(state.range(0)));
  const int n = static_cast<int>(state.range(1)), B = static_cast<int>(state.range(2));
  Actor<float> actor(cfg);
  casrl::SplitMix64 rng(1);
  actor.init(rng);
  FastActor fast(cfg);
  fast.load(actor.params());
  const auto batch = make_batch(rng, B, n, n);
  std::vector<float> probs;
  for (auto _ : state) {
    fast.probs(batch, probs);
    benchmark::DoNotOptimize(probs.data());
  }
  state.counters["decisions/s"] =
      benchmark::Counter(static_cast<double>(B), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Decision)
    ->ArgNames({"paper0_cpu1", "others", "B"})
    ->Args({0, 1, 1})
    ->Args({0, 3, 1})
    ->Args({0, 9, 1})
    ->Args({0, 9, 10})
    ->Args({1, 1, 1})
    ->Args({1, 3, 1})
    ->Args({1, 9, 1})
    ->Args({1, 9, 10})
    ->Unit(benchmark::kMicrosecond);

// The same decision through the training forward (for comparison with the fast path).
void BM_DecisionTrainingForward(benchmark::State& state) {
  const auto cfg = actor_preset(preset_name(state.range(0)));
  const int n = static_cast<int>(state.range(1)), B = static_cast<int>(state.range(2));
  Actor<float> actor(cfg);
  casrl::SplitMix64 rng(1);
  actor.init(rng);
  const auto batch = make_batch(rng, B, n, n);
  std::vector<float> logits;
  for (auto _ : state) {
    actor.forward(batch, logits);
    benchmark::DoNotOptimize(logits.data());
  }
}
BENCHMARK(BM_DecisionTrainingForward)
    ->ArgNames({"paper0_cpu1", "others", "B"})
    ->Args({0, 1, 1})
    ->Args({0, 9, 10})
    ->Args({1, 1, 1})
    ->Args({1, 9, 10})
    ->Unit(benchmark::kMicrosecond);

// One training Linear on binary spikes, forward y = W x + b and weight gradient gy x^T, sparse kernels against
// Eigen's GEMM: args = width (in = out), active inputs per mille, 1 = sparse kernels / 0 = GEMM. 10,240 columns
// (1,024 samples of ~3.3 positions at T = 3).
void BM_SpikeLinear(benchmark::State& state) {
  namespace bl = casrl::snn::blocks;
  const int width = static_cast<int>(state.range(0));
  const double density = static_cast<double>(state.range(1)) / 1000.0;
  const bool sparse = state.range(2) != 0;
  const int cols = 10240;
  ParamSet<float> ps;
  const bl::Lin lin = bl::add_linear(ps, "l", width, width);
  casrl::SplitMix64 rng(3);
  ps.init_default(rng);
  bl::Mat<float> x(width, cols), y, gy(width, cols);
  for (Eigen::Index k = 0; k < x.size(); ++k) x(k) = rng.uniform(0.0, 1.0) < density ? 1.0F : 0.0F;
  for (Eigen::Index k = 0; k < gy.size(); ++k) gy(k) = static_cast<float>(rng.uniform(-1.0, 1.0));
  bl::SpikeOperand<float> op;
  bl::SpikeLinearScratch scratch;
  for (auto _ : state) {
    op.set(x, true, sparse ? 1.0 : 0.0);
    bl::spike_linear(ps, lin, op, y, false, scratch);
    bl::spike_linear_grad(ps, lin, op, gy, scratch);
    benchmark::DoNotOptimize(y.data());
  }
}
BENCHMARK(BM_SpikeLinear)
    ->ArgNames({"width", "permille", "sparse"})
    ->ArgsProduct({{64, 512}, {100, 300, 500, 700}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);

// One PPO step on 1,024 samples with 1..9 other agents: actor + critic forward and backward, objective, clip, Adam.
void BM_PpoStep(benchmark::State& state) {
  const std::string preset = preset_name(state.range(0));
  const auto acfg = actor_preset(preset);
  const auto ccfg = critic_preset(preset);
  Actor<float> actor(acfg);
  Critic<float> critic(ccfg);
  casrl::SplitMix64 rng(2);
  actor.init(rng);
  critic.init(rng);
  const int B = 1024;
  const auto batch = make_batch(rng, B, 1, 9);
  std::vector<int> actions(B);
  std::vector<float> old_logp(B), adv(B), ret(B);
  for (int b = 0; b < B; ++b) {
    actions[static_cast<std::size_t>(b)] = static_cast<int>(rng.uniform_int(0, acfg.n_actions - 1));
    old_logp[static_cast<std::size_t>(b)] = static_cast<float>(rng.uniform(-3.0, -1.5));
    adv[static_cast<std::size_t>(b)] = static_cast<float>(rng.uniform(-1.0, 1.0));
    ret[static_cast<std::size_t>(b)] = static_cast<float>(rng.uniform(-1.0, 1.0));
  }
  Adam<float> adam(1e-4);
  std::vector<ParamSet<float>*> sets{&actor.params(), &critic.params()};
  std::vector<float> logits, value;
  PpoCoefs coefs;
  auto ppo_step = [&] {
    actor.params().zero_grad();
    critic.params().zero_grad();
    actor.forward(batch, logits);
    critic.forward(batch, value);
    const auto r = ppo_objective(logits, acfg.n_actions, actions, old_logp, adv, ret, value, coefs);
    actor.backward(r.grad_logits);
    critic.backward(r.grad_value);
    clip_grad_norm(sets, 0.5);
    adam.step(sets);
  };
  ppo_step();  // warm-up: PPO runs 10 epochs on the same memory, so the caches are sized after the first
  for (auto _ : state) {
    ppo_step();
    benchmark::DoNotOptimize(actor.params()[0].value.data());
  }
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(B), benchmark::Counter::kIsIterationInvariantRate);
  for (const auto& l : actor.spike_counts()) state.counters["rate_" + l.layer] = l.rate();
}
BENCHMARK(BM_PpoStep)->ArgNames({"paper0_cpu1"})->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same PPO step through the learner (rl::Learner: batch building from the replay memory, the batch split by
// cost across `threads` network replicas, gradients summed): one epoch over 1,024 transitions with 1..9 others.
// args = preset, threads. Compare with BM_PpoStep's one-thread row (issue 9: 2 threads >= 3x 55860cc's row).
void BM_LearnerPpoStep(benchmark::State& state) {
  const std::string preset = preset_name(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const auto acfg = actor_preset(preset);
  const auto ccfg = critic_preset(preset);
  auto actor = make_actor<float>("spikegtr_atf", acfg);
  auto critic = make_critic<float>("gtr_mean", ccfg);
  casrl::SplitMix64 rng(2);
  actor->params().init_default(rng);
  critic->params().init_default(rng);
  const int B = 1024;
  casrl::rl::ReplayMemory memory(B);
  for (int b = 0; b < B; ++b) {
    casrl::rl::Transition t;
    for (auto& h : t.host) h = static_cast<float>(rng.uniform(-1.0, 1.0));
    t.n = static_cast<int>(rng.uniform_int(1, 9));
    for (int k = 0; k < t.n * kOtherDim; ++k) t.other.push_back(static_cast<float>(rng.uniform(-1.5, 1.5)));
    t.action = static_cast<int>(rng.uniform_int(0, acfg.n_actions - 1));
    t.logp = static_cast<float>(rng.uniform(-3.0, -1.5));
    t.adv = static_cast<float>(rng.uniform(-1.0, 1.0));
    t.ret = static_cast<float>(rng.uniform(-1.0, 1.0));
    memory.push(std::move(t));
  }
  casrl::rl::PpoParams params;
  params.epochs = 1;
  casrl::rl::Learner learner(*actor, *critic, params, threads, "spikegtr_atf", acfg, "gtr_mean", ccfg);
  const casrl::rl::UpdateRates rates{1e-4, 0.02};
  learner.update(memory, rates, rng);  // warm-up (caches sized)
  for (auto _ : state) {
    const auto stats = learner.update(memory, rates, rng);
    benchmark::DoNotOptimize(stats.total_loss);
  }
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(B), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_LearnerPpoStep)
    ->ArgNames({"paper0_cpu1", "threads"})
    ->ArgsProduct({{0, 1}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

// As every casrl process (core/cli_main.h); CASRL_BENCH_GLIBC_MALLOC=1 keeps glibc's defaults, for comparison.
int main(int argc, char** argv) {
  if (std::getenv("CASRL_BENCH_GLIBC_MALLOC") == nullptr) casrl::keep_freed_memory();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
