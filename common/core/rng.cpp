#include "core/rng.h"

namespace casrl {

namespace {
std::uint64_t mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
}  // namespace

std::int64_t SplitMix64::uniform_int(std::int64_t lo, std::int64_t hi) {
  __extension__ using u128 = unsigned __int128;
  const auto span = static_cast<u128>(static_cast<std::uint64_t>(hi - lo) + 1U);
  const auto r = static_cast<u128>(next());
  return lo + static_cast<std::int64_t>((r * span) >> 64);
}

std::uint64_t derive_seed(std::uint64_t run_seed, std::initializer_list<std::uint64_t> path) {
  std::uint64_t h = mix(run_seed + 0x9E3779B97F4A7C15ULL);
  for (std::uint64_t id : path) h = mix(h ^ mix(id + 0x632BE59BD9B4E019ULL));
  return h;
}

}  // namespace casrl
