#pragma once
// Helpers shared by the snn unit tests: random batches with garbage padding.
#include <vector>

#include "core/rng.h"
#include "snn/batch.h"

namespace snn_test {

template <class S>
casrl::snn::Batch<S> random_batch(casrl::SplitMix64& rng, int B, int N_max, int min_len = 1) {
  casrl::snn::Batch<S> b;
  b.B = B;
  b.N_max = N_max;
  for (int i = 0; i < B * 4; ++i) b.host.push_back(static_cast<S>(rng.uniform(-1.5, 1.5)));
  for (int i = 0; i < B; ++i) b.lengths.push_back(static_cast<int>(rng.uniform_int(min_len, N_max)));
  b.other.resize(static_cast<std::size_t>(B) * static_cast<std::size_t>(N_max) * 7);
  for (int s = 0; s < B; ++s) {
    for (int i = 0; i < N_max; ++i) {
      for (int k = 0; k < 7; ++k) {
        const bool pad = i >= b.lengths[static_cast<std::size_t>(s)];
        b.other[(static_cast<std::size_t>(s) * static_cast<std::size_t>(N_max) + static_cast<std::size_t>(i)) * 7 +
                static_cast<std::size_t>(k)] = static_cast<S>(pad ? rng.uniform(-25.0, 25.0) : rng.uniform(-2.0, 2.0));
      }
    }
  }
  return b;
}

}  // namespace snn_test
