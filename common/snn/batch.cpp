#include "snn/batch.h"

#include "core/error.h"
#include "snn/config.h"

namespace casrl::snn {

template <class S>
void Batch<S>::check(const std::string& what) const {
  const auto B_ = static_cast<std::size_t>(B), N = static_cast<std::size_t>(N_max);
  if (B < 0 || N_max < 0) throw InputError(what + ": negative batch size");
  if (host.size() != B_ * kHostDim) {
    throw InputError(what + ": host has " + std::to_string(host.size()) +
                     " values, expected B*4 = " + std::to_string(B_ * kHostDim));
  }
  if (other.size() != B_ * N * kOtherDim) {
    throw InputError(what + ": other has " + std::to_string(other.size()) +
                     " values, expected B*N_max*7 = " + std::to_string(B_ * N * kOtherDim));
  }
  if (lengths.size() != B_)
    throw InputError(what + ": lengths has " + std::to_string(lengths.size()) + " values, expected B");
  for (std::size_t b = 0; b < B_; ++b) {
    if (lengths[b] < 0 || lengths[b] > N_max) {
      throw InputError(what + ": lengths[" + std::to_string(b) + "] = " + std::to_string(lengths[b]) +
                       " outside [0, N_max]");
    }
  }
}

template <class S>
int Batch<S>::positions() const {
  int p = 0;
  for (int n : lengths) p += n;
  return p;
}

template struct Batch<float>;
template struct Batch<double>;

}  // namespace casrl::snn
