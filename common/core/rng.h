#pragma once
// Explicit randomness: every random draw in casrl comes from a SplitMix64 stream whose seed is derived
// from (run seed, worker id, episode, purpose), so any run can be repeated exactly.
#include <cstdint>
#include <initializer_list>

namespace casrl {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed = 0) : state_(seed) {}

  std::uint64_t next() {
    state_ += 0x9E3779B97F4A7C15ULL;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  // A double in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Integer in [lo, hi] inclusive (rejection-free multiply-shift; bias < 2^-32 for small ranges).
  std::int64_t uniform_int(std::int64_t lo, std::int64_t hi);

  std::uint64_t state() const { return state_; }
  void set_state(std::uint64_t s) { state_ = s; }

 private:
  std::uint64_t state_;
};

// Seed of an independent stream: a hash of the run seed and a path of ids (worker, episode, purpose ...).
std::uint64_t derive_seed(std::uint64_t run_seed, std::initializer_list<std::uint64_t> path);

inline SplitMix64 make_stream(std::uint64_t run_seed, std::initializer_list<std::uint64_t> path) {
  return SplitMix64(derive_seed(run_seed, path));
}

}  // namespace casrl
