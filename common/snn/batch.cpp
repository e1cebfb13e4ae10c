#include "snn/batch.h"

#include <algorithm>

#include "core/error.h"
#include "snn/config.h"

namespace casrl::snn {

namespace {
std::size_t uz(int v) { return static_cast<std::size_t>(v); }
}  // namespace

template <class S>
void Batch<S>::clear() {
  B = 0;
  host.clear();
  other.clear();
  lengths.clear();
  offsets.assign(1, 0);
}

template <class S>
typename Batch<S>::Slot Batch<S>::add(int n) {
  if (n < 0) throw InputError("batch: a sample with " + std::to_string(n) + " rows");
  if (offsets.empty()) offsets.push_back(0);
  const std::size_t h0 = host.size(), o0 = other.size();
  host.resize(h0 + kHostDim);
  other.resize(o0 + uz(n) * kOtherDim);
  lengths.push_back(n);
  offsets.push_back(offsets.back() + n);
  ++B;
  return Slot{std::span<S, kHostDim>(host.data() + h0, kHostDim), std::span<S>(other.data() + o0, uz(n) * kOtherDim)};
}

template <class S>
void Batch<S>::add(const S* host4, int n, const S* rows) {
  const Slot s = add(n);
  std::copy(host4, host4 + kHostDim, s.host.begin());
  std::copy(rows, rows + uz(n) * kOtherDim, s.other.begin());
}

template <class S>
void Batch<S>::reserve(int samples, int positions_) {
  host.reserve(uz(samples) * kHostDim);
  other.reserve(uz(positions_) * kOtherDim);
  lengths.reserve(uz(samples));
  offsets.reserve(uz(samples) + 1);
}

template <class S>
int Batch<S>::max_length() const {
  int m = 0;
  for (int n : lengths) m = std::max(m, n);
  return m;
}

template <class S>
void Batch<S>::check(const std::string& what) const {
  if (B < 0) throw InputError(what + ": negative batch size");
  const auto B_ = uz(B);
  if (host.size() != B_ * kHostDim) {
    throw InputError(what + ": host has " + std::to_string(host.size()) +
                     " values, expected B*4 = " + std::to_string(B_ * kHostDim));
  }
  if (lengths.size() != B_)
    throw InputError(what + ": lengths has " + std::to_string(lengths.size()) + " values, expected B");
  if (offsets.size() != B_ + 1 || offsets[0] != 0)
    throw InputError(what + ": offsets has " + std::to_string(offsets.size()) + " values, expected B + 1 from 0");
  for (std::size_t b = 0; b < B_; ++b) {
    if (lengths[b] < 0) throw InputError(what + ": lengths[" + std::to_string(b) + "] = " + std::to_string(lengths[b]));
    if (offsets[b + 1] != offsets[b] + lengths[b])
      throw InputError(what + ": offsets[" + std::to_string(b + 1) + "] does not follow lengths[" + std::to_string(b) + "]");
  }
  if (other.size() != uz(positions()) * kOtherDim) {
    throw InputError(what + ": other has " + std::to_string(other.size()) + " values, expected positions*7 = " +
                     std::to_string(uz(positions()) * kOtherDim));
  }
}

template <class S>
Batch<S> Batch<S>::from_padded(int B, int N_max, const std::vector<S>& host, const std::vector<S>& other,
                               const std::vector<int>& lengths, const std::string& what) {
  if (B < 0 || N_max < 0) throw InputError(what + ": negative batch size");
  if (host.size() != uz(B) * kHostDim) {
    throw InputError(what + ": host has " + std::to_string(host.size()) +
                     " values, expected B*4 = " + std::to_string(uz(B) * kHostDim));
  }
  if (other.size() != uz(B) * uz(N_max) * kOtherDim) {
    throw InputError(what + ": other has " + std::to_string(other.size()) + " values, expected B*N_max*7 = " +
                     std::to_string(uz(B) * uz(N_max) * kOtherDim));
  }
  if (lengths.size() != uz(B))
    throw InputError(what + ": lengths has " + std::to_string(lengths.size()) + " values, expected B");
  Batch out;
  for (std::size_t b = 0; b < uz(B); ++b) {
    if (lengths[b] < 0 || lengths[b] > N_max) {
      throw InputError(what + ": lengths[" + std::to_string(b) + "] = " + std::to_string(lengths[b]) +
                       " outside [0, N_max]");
    }
    out.add(host.data() + b * kHostDim, lengths[b], other.data() + b * uz(N_max) * kOtherDim);
  }
  return out;
}

template <class S>
std::vector<S> Batch<S>::padded(const std::vector<S>& per_position, int F, int N_max, S fill) const {
  if (per_position.size() != uz(positions()) * uz(F))
    throw InputError("batch: " + std::to_string(per_position.size()) + " per-position values, expected P*F");
  if (max_length() > N_max) throw InputError("batch: a sample is longer than N_max = " + std::to_string(N_max));
  std::vector<S> out(uz(B) * uz(N_max) * uz(F), fill);
  for (std::size_t b = 0; b < uz(B); ++b) {
    std::copy(per_position.begin() + static_cast<std::ptrdiff_t>(uz(offsets[b]) * uz(F)),
              per_position.begin() + static_cast<std::ptrdiff_t>(uz(offsets[b + 1]) * uz(F)),
              out.begin() + static_cast<std::ptrdiff_t>(b * uz(N_max) * uz(F)));
  }
  return out;
}

template struct Batch<float>;
template struct Batch<double>;

}  // namespace casrl::snn
