#pragma once
// Layouts of variable-length batches (only valid rows are computed), packing, pooling over the valid rows, and
// Linear registration. Matrices hold one column per position; spiking blocks hold T steps side by side
// (column t * P + p).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>
#include <type_traits>
#include <vector>

#include "snn/batch.h"
#include "snn/config.h"
#include "snn/detail/eigen_ops.h"
#include "snn/params.h"

namespace casrl::snn::blocks {

using detail::Lin;
using detail::Mat;
using detail::Vec;
using detail::Spike;
using Idx = Eigen::Index;

inline std::size_t uz(int v) { return static_cast<std::size_t>(v); }

// The reference's padding row after input normalisation (spec §1.7). The LSTM networks read it when n = 0 (their
// readout index is clipped to 1, spec §6.6/§6.7.1), so the result never depends on the batch's padding values.
inline constexpr double kPaddingRow[kOtherDim] = {-2.0, -2.0, 0.0, 0.0, -0.5, 0.0, 9.0};

// Registers name.weight [out, in] (+ name.bias [out]) with init U(-bound, bound); bound <= 0 means 1/sqrt(in).
template <class S>
Lin add_linear(ParamSet<S>& ps, const std::string& name, int out, int in, bool bias = true, double bound = 0.0) {
  const double bd = bound > 0.0 ? bound : 1.0 / std::sqrt(static_cast<double>(in));
  Lin l;
  l.out = out;
  l.in = in;
  l.w = ps.add(name + ".weight", {out, in}, -bd, bd);
  if (bias) l.b = ps.add(name + ".bias", {out}, -bd, bd);
  return l;
}

template <class S>
void set_trainable(ParamSet<S>& ps, const Lin& l, bool on) {
  ps[uz(l.w)].trainable = on;
  if (l.b >= 0) ps[uz(l.b)].trainable = on;
}

// ---------------------------------------------------------------------------------------------------------------
// Packing

// Sample-major: position off[b] + i holds agent i < len[b] of sample b.
struct Layout {
  int B = 0, N_max = 0, P = 0;
  std::vector<int> len, off;  // off has B + 1 entries: the batch's own offsets
  void build(const std::vector<int>& lengths) {
    B = static_cast<int>(lengths.size());
    len = lengths;
    N_max = 0;
    for (int n : len) N_max = std::max(N_max, n);
    off.assign(uz(B) + 1, 0);
    for (std::size_t b = 0; b < uz(B); ++b) off[b + 1] = off[b] + len[b];
    P = off[uz(B)];
  }
  int col(int b, int i) const { return off[uz(b)] + i; }
  int rows(int b) const { return len[uz(b)]; }   // rows the network computes
  int real(int b) const { return len[uz(b)]; }   // rows taken from the batch
};

// Step-major for recurrences (PyTorch's packed sequence): samples sorted by length, longest first; step k holds the
// active[k] samples with len > k, as ranks 0..active[k]-1, at columns step_off[k] .. step_off[k] + active[k] - 1.
// The previous step of every active sample is then the first active[k] columns of step k - 1.
// len = max(n, 1): a sample without other agents runs one step on kPaddingRow.
struct SeqLayout {
  int B = 0, N_max = 0, P = 0, steps = 0;
  std::vector<int> n, len, rank, active, step_off;
  void build(const std::vector<int>& lengths) {
    B = static_cast<int>(lengths.size());
    n = lengths;
    N_max = 0;
    for (int v : n) N_max = std::max(N_max, v);
    len.resize(uz(B));
    for (std::size_t b = 0; b < uz(B); ++b) len[b] = std::max(n[b], 1);
    std::vector<int> order(uz(B));
    for (int b = 0; b < B; ++b) order[uz(b)] = b;
    std::stable_sort(order.begin(), order.end(), [&](int a, int c) { return len[uz(a)] > len[uz(c)]; });
    rank.resize(uz(B));
    for (int r = 0; r < B; ++r) rank[uz(order[uz(r)])] = r;
    steps = B > 0 ? len[uz(order[0])] : 0;
    active.assign(uz(steps), 0);
    for (int b = 0; b < B; ++b) {
      for (int k = 0; k < len[uz(b)]; ++k) ++active[uz(k)];
    }
    step_off.assign(uz(steps) + 1, 0);
    for (std::size_t k = 0; k < uz(steps); ++k) step_off[k + 1] = step_off[k] + active[k];
    P = step_off[uz(steps)];
  }
  int col(int b, int k) const { return step_off[uz(k)] + rank[uz(b)]; }
  int last(int b) const { return col(b, len[uz(b)] - 1); }
  int rows(int b) const { return len[uz(b)]; }
  int real(int b) const { return n[uz(b)]; }
};

// [7 x P]: the valid rows; rows beyond real(b) (only the n = 0 step of SeqLayout) get kPaddingRow. A sample-major
// Layout has the batch's own order, so its input is the batch's rows as they are.
template <class S, class L>
void pack_other(const Batch<S>& batch, const L& lay, Mat<S>& X) {
  if constexpr (std::is_same_v<L, Layout>) {
    X = Eigen::Map<const Mat<S>>(batch.other.data(), kOtherDim, lay.P);
  } else {
    X.resize(kOtherDim, lay.P);
    for (int b = 0; b < lay.B; ++b) {
      const S* src = batch.rows(b);
      for (int i = 0; i < lay.rows(b); ++i) {
        const Idx c = lay.col(b, i);
        const double* pad = kPaddingRow;
        for (int k = 0; k < kOtherDim; ++k)
          X(k, c) = i < lay.real(b) ? src[uz(i) * kOtherDim + uz(k)] : static_cast<S>(pad[k]);
      }
    }
  }
}
template <class S, class L>
Mat<S> pack_other(const Batch<S>& batch, const L& lay) {
  Mat<S> X;
  pack_other(batch, lay, X);
  return X;
}

template <class S>
void pack_host(const Batch<S>& batch, Mat<S>& H) {
  H.resize(kHostDim, batch.B);
  for (int b = 0; b < batch.B; ++b) {
    for (int k = 0; k < kHostDim; ++k) H(k, b) = batch.host[uz(b) * kHostDim + uz(k)];
  }
}

// The gradient of the batch's rows, [P, 7] in the batch's order (the n = 0 padding row of SeqLayout is dropped).
template <class S, class L>
void unpack_other_grad(const L& lay, const Mat<S>& gX, std::vector<S>& dother) {
  if constexpr (std::is_same_v<L, Layout>) {
    dother.assign(gX.data(), gX.data() + gX.size());
  } else {
    std::size_t rows = 0;
    for (int b = 0; b < lay.B; ++b) rows += uz(lay.real(b));
    dother.assign(rows * kOtherDim, S(0));
    S* dst = dother.data();
    for (int b = 0; b < lay.B; ++b) {
      for (int i = 0; i < lay.real(b); ++i, dst += kOtherDim) {
        for (int k = 0; k < kOtherDim; ++k) dst[k] = gX(k, lay.col(b, i));
      }
    }
  }
}

template <class S>
void unpack_host_grad(const Mat<S>& gH, std::vector<S>& dhost) {
  dhost.assign(static_cast<std::size_t>(gH.cols()) * kHostDim, S(0));
  for (Idx b = 0; b < gH.cols(); ++b) {
    for (int k = 0; k < kHostDim; ++k) dhost[static_cast<std::size_t>(b) * kHostDim + uz(k)] = gH(k, b);
  }
}

// out[:, t*B + b] = scale[b] * sum_{i < len b} x[:, t*P + off b + i] for T steps.
template <class S>
void pool_rows(const Layout& lay, int T, const Mat<S>& x, const std::vector<S>& scale, Mat<S>& out) {
  out.setZero(x.rows(), static_cast<Idx>(T) * lay.B);
  for (int t = 0; t < T; ++t) {
    for (int b = 0; b < lay.B; ++b) {
      const int nb = lay.len[uz(b)];
      if (nb == 0) continue;
      out.col(static_cast<Idx>(t) * lay.B + b) =
          detail::row_sums(x.middleCols(static_cast<Idx>(t) * lay.P + lay.off[uz(b)], nb)) * scale[uz(b)];
    }
  }
}

// Backward of pool_rows: every pooled row receives scale[b] times its sample's gradient.
template <class S>
void pool_rows_back(const Layout& lay, int T, const Mat<S>& g, const std::vector<S>& scale, Mat<S>& gx) {
  gx.resize(g.rows(), static_cast<Idx>(T) * lay.P);
  for (int t = 0; t < T; ++t) {
    for (int b = 0; b < lay.B; ++b) {
      const auto gb = (g.col(static_cast<Idx>(t) * lay.B + b) * scale[uz(b)]).eval();
      for (int i = 0; i < lay.len[uz(b)]; ++i) gx.col(static_cast<Idx>(t) * lay.P + lay.off[uz(b)] + i) = gb;
    }
  }
}

// Mean weights float(1/n) computed in double (spec §6.7: multiplied, never divided); an empty mean pools to 0
// (the reference divides by 0, defect 6.8 item 5; it never feeds n = 0).
template <class S>
std::vector<S> mean_scale(const std::vector<int>& len) {
  std::vector<S> s(len.size());
  for (std::size_t b = 0; b < len.size(); ++b) s[b] = len[b] > 0 ? static_cast<S>(1.0 / static_cast<double>(len[b])) : S(0);
  return s;
}

}  // namespace casrl::snn::blocks
