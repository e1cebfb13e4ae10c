#pragma once
// Helpers shared by the snn unit tests: random packed batches.
#include <vector>

#include "core/rng.h"
#include "snn/batch.h"

namespace snn_test {

// B samples of min_len..max_len rows each.
template <class S>
casrl::snn::Batch<S> random_batch(casrl::SplitMix64& rng, int B, int max_len, int min_len = 1) {
  casrl::snn::Batch<S> b;
  for (int s = 0; s < B; ++s) {
    const auto slot = b.add(static_cast<int>(rng.uniform_int(min_len, max_len)));
    for (S& v : slot.host) v = static_cast<S>(rng.uniform(-1.5, 1.5));
    for (S& v : slot.other) v = static_cast<S>(rng.uniform(-2.0, 2.0));
  }
  return b;
}

// Samples with the given lengths.
template <class S>
casrl::snn::Batch<S> random_batch_of(casrl::SplitMix64& rng, const std::vector<int>& lengths) {
  casrl::snn::Batch<S> b;
  for (int n : lengths) {
    const auto slot = b.add(n);
    for (S& v : slot.host) v = static_cast<S>(rng.uniform(-1.5, 1.5));
    for (S& v : slot.other) v = static_cast<S>(rng.uniform(-2.0, 2.0));
  }
  return b;
}

// Samples [first, first + n) of a batch as a batch of their own.
template <class S>
casrl::snn::Batch<S> slice(const casrl::snn::Batch<S>& b, int first, int n) {
  casrl::snn::Batch<S> o;
  for (int s = first; s < first + n; ++s) {
    o.add(b.host.data() + static_cast<std::size_t>(s) * 4, b.lengths[static_cast<std::size_t>(s)], b.rows(s));
  }
  return o;
}

// The same samples in float.
inline casrl::snn::Batch<float> to_float(const casrl::snn::Batch<double>& b) {
  casrl::snn::Batch<float> f;
  f.B = b.B;
  f.lengths = b.lengths;
  f.offsets = b.offsets;
  for (double x : b.host) f.host.push_back(static_cast<float>(x));
  for (double x : b.other) f.other.push_back(static_cast<float>(x));
  return f;
}

}  // namespace snn_test
