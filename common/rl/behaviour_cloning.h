#pragma once
// A warm start by behaviour cloning from ORCA (issue 10's optional lever, reported apart from the from-scratch
// recipe): ORCA drives every agent of the training scenarios; each learning agent's observation is labelled with the
// discrete action nearest ORCA's and with its discounted return under the training reward. The actor is fitted by
// cross-entropy and the critic by squared error, both through the networks' own backward passes (surrogate
// gradients for the SNN). `casrl bc` writes the result as an update-0 checkpoint for `casrl train --init-from`.
#include <atomic>
#include <cstdint>
#include <functional>
#include <vector>

#include "config/casrl.pb.h"
#include "core/progress.h"
#include "core/rng.h"
#include "sim/action.h"
#include "snn/batch.h"
#include "snn/net.h"

namespace casrl::rl {

// The discrete action (spec §4) nearest a continuous one: the closest velocity in the agent's frame, heading
// change breaking ties between the zero-speed actions.
int nearest_action(const sim::Action& a, double pref_speed_mps);

struct Demonstrations {
  snn::Batch<float> inputs;  // training normalisation, max_agents - 1 others observed
  std::vector<int> labels;   // nearest_action of ORCA's decision
  std::vector<float> returns;  // discounted return of the rest of the agent's episode (0 after its end)
  std::int64_t episodes = 0;
};

// Which demonstrations a stream draws: a split of one run seed never shares episodes with another.
enum class DemoSplit : std::uint64_t { kTrain = 1, kHeldOut = 2 };

// At least `samples` decisions of learning agents in training scenarios of up to `max_agents` agents, every agent
// driven by ORCA; episode e is drawn from make_stream(seed, {kBcStream, split, e}). Only finished episodes are kept,
// so every return is complete.
Demonstrations collect_orca_demonstrations(const config::TrainConfig& cfg, int max_agents, std::int64_t samples,
                                           std::uint64_t seed, DemoSplit split);

// The minibatch shuffle of behaviour_clone for run seed `seed`: apart from the demonstrations' and the training
// run's streams.
SplitMix64 bc_shuffle_stream(std::uint64_t seed);

struct BcOptions {
  int epochs = 5;
  int minibatch = 1024;
  double lr = 1e-3;
  double value_coef = 1.0;
  const std::atomic<bool>* stop = nullptr;  // set: finish the current minibatch and return what is done
  Progress* progress = nullptr;             // ticked by the samples of each minibatch
};

struct BcEpochStats {
  int epoch = 0;
  double train_loss = 0;       // cross-entropy, mean over the epoch's minibatches
  double value_mse = 0;        // mean over the epoch's minibatches
  double held_out_agreement = 0;  // arg-max == label on the held-out demonstrations
  double held_out_value_mse = 0;
};

// Share of `d` whose arg-max action is its label, and the critic's mean squared error on its returns.
std::pair<double, double> bc_scores(snn::ActorNet<float>& actor, snn::ValueNet<float>& critic, const Demonstrations& d);

// Fits `actor` and `critic` to `train` (minibatches shuffled with `rng`, one Adam per network) and scores
// `held_out` after every epoch; `on_epoch` (optional) sees each epoch's numbers. A stop request ends it after the
// current minibatch (the last epoch is then partial and not reported).
std::vector<BcEpochStats> behaviour_clone(snn::ActorNet<float>& actor, snn::ValueNet<float>& critic,
                                          const Demonstrations& train, const Demonstrations& held_out,
                                          const BcOptions& opt, SplitMix64& rng,
                                          const std::function<void(const BcEpochStats&)>& on_epoch = {});

}  // namespace casrl::rl
