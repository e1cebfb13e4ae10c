#pragma once
// What a rollout produces and where it goes: per-agent trajectory segments (spec §7.2) handed to an
// ExperienceSink, and the WeightSource a rollout pulls new policy weights from. The in-process adapters here
// serve tests and `casrl train`; the DDS transport provides the same interfaces across processes.
#include <array>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <vector>

#include "snn/params.h"

namespace casrl::rl {

struct Transition {
  std::array<float, 4> host{};  // normalised host state
  int n = 0;                    // observed other agents
  std::vector<float> other;     // n x 7 normalised rows (valid rows only)
  int action = 0;
  float logp = 0;   // log pi_old(a | s)
  float value = 0;  // V_old(s)
  float reward = 0;
  float ret = 0;  // GAE return = adv + value
  float adv = 0;  // GAE advantage (not normalised)
  std::int64_t policy_version = 0;
};

// One agent's segment: up to T_train steps, ended by done (bootstrap 0) or by the length (bootstrap V(s')).
struct Segment {
  std::uint32_t worker_id = 0;
  std::uint32_t env = 0;
  std::uint32_t agent = 0;
  bool terminal = false;  // the agent's episode ended (goal, collision or timeout)
  std::vector<Transition> steps;
};

class ExperienceSink {
 public:
  virtual ~ExperienceSink() = default;
  virtual void push(Segment&& segment) = 0;
};

// Policy weights with their version (actor and critic: the rollout needs V(s) for GAE).
struct Weights {
  std::int64_t version = 0;
  snn::ParamSet<float> actor;
  snn::ParamSet<float> critic;
};

class WeightSource {
 public:
  virtual ~WeightSource() = default;
  // Copies weights newer than `have_version` into `into`; returns false when there is nothing newer.
  virtual bool fetch(std::int64_t have_version, Weights& into) = 0;
};

// In-process WeightSource: the learner publishes, rollouts fetch (thread-safe).
class InProcessWeights final : public WeightSource {
 public:
  void publish(std::int64_t version, const snn::ParamSet<float>& actor, const snn::ParamSet<float>& critic);
  bool fetch(std::int64_t have_version, Weights& into) override;
  std::int64_t version() const;

 private:
  mutable std::mutex mu_;
  std::optional<Weights> latest_;
};

// FIFO replay memory of spec §7.2: when full, the oldest transition is dropped.
class ReplayMemory final : public ExperienceSink {
 public:
  explicit ReplayMemory(std::size_t capacity) : capacity_(capacity) {}
  void push(Segment&& segment) override;
  void push(Transition&& t);
  std::size_t size() const { return data_.size(); }
  std::size_t capacity() const { return capacity_; }
  bool full() const { return data_.size() >= capacity_; }
  void set_capacity(std::size_t c) { capacity_ = c; }
  void clear() { data_.clear(); }
  const std::deque<Transition>& data() const { return data_; }
  std::int64_t dropped() const { return dropped_; }

 private:
  std::size_t capacity_;
  std::deque<Transition> data_;
  std::int64_t dropped_ = 0;
};

// GAE over one segment (spec §7.2): delta_t = r_t + gamma V_{t+1} - V_t, A_t = delta_t + gamma lambda A_{t+1},
// return_t = A_t + V_t, with V after the last step = `bootstrap` (0 when the episode ended).
void compute_gae(std::vector<Transition>& steps, float bootstrap, double gamma, double lambda);

}  // namespace casrl::rl
