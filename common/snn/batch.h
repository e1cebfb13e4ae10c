#pragma once
// A batch of decisions with a variable number of other agents per sample, packed: only valid rows are stored,
// sample b's n = lengths[b] rows at row offsets[b] (no padding row is ever materialised). The networks read it as
// it is; the padded layout [B, N_max, 7] of the reference exists only at the fixture boundary (from_padded).
#include <span>
#include <string>
#include <vector>

#include "snn/config.h"

namespace casrl::snn {

template <class S>
struct Batch {
  int B = 0;
  std::vector<S> host;          // [B, 4]
  std::vector<S> other;         // [P, 7], P = positions(): sample b's rows at offsets[b] .. offsets[b+1]-1
  std::vector<int> lengths;     // [B], lengths[b] >= 0
  std::vector<int> offsets{0};  // [B + 1], offsets[0] = 0, offsets[b+1] = offsets[b] + lengths[b]

  // Where add() wants a sample's values written.
  struct Slot {
    std::span<S, kHostDim> host;
    std::span<S> other;  // n rows of 7
  };

  void clear();
  // Appends a sample with n rows and returns where to write it (valid until the next add or clear).
  Slot add(int n);
  // Appends a copy of a sample: 4 host values and n rows of 7.
  void add(const S* host4, int n, const S* rows);
  void reserve(int samples, int positions);

  // Sum of lengths: the number of valid positions.
  int positions() const { return offsets.empty() ? 0 : offsets.back(); }
  // Longest sample (0 for an empty batch).
  int max_length() const;
  const S* rows(int b) const { return other.data() + static_cast<std::size_t>(offsets[static_cast<std::size_t>(b)]) * kOtherDim; }
  // Throws InputError when the sizes disagree or a length or offset is wrong; `what` names the source.
  void check(const std::string& what = "batch") const;

  // The reference's layout: other [B, N_max, 7] with rows i >= lengths[b] ignored (they are padding).
  static Batch from_padded(int B, int N_max, const std::vector<S>& host, const std::vector<S>& other,
                           const std::vector<int>& lengths, const std::string& what = "batch");
  // Per-position values [P, F] scattered into [B, N_max, F] with `fill` at padding.
  std::vector<S> padded(const std::vector<S>& per_position, int F, int N_max, S fill = S(0)) const;
};

}  // namespace casrl::snn
