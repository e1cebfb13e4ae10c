#pragma once
// A batch of decisions with a variable number of other agents per sample (batch-first, padded to N_max).
#include <string>
#include <vector>

namespace casrl::snn {

template <class S>
struct Batch {
  int B = 0;
  int N_max = 0;
  std::vector<S> host;       // [B, 4]
  std::vector<S> other;      // [B, N_max, 7]; rows i >= lengths[b] are padding and are never read
  std::vector<int> lengths;  // [B], 0 <= lengths[b] <= N_max

  // Throws InputError when the sizes disagree or a length is out of range; `what` names the source.
  void check(const std::string& what = "batch") const;
  // Sum of lengths: the number of valid positions.
  int positions() const;
};

}  // namespace casrl::snn
