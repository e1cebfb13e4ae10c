#pragma once
// Internal to the snn .cpp files: Eigen types, spike functions, surrogate gradients and neuron scans.
// Keep this out of public headers (heavy templates).
#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "snn/params.h"

namespace casrl::snn::detail {

template <class S>
using Mat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;  // column-major: one column per position
template <class S>
using MatR = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class S>
using Vec = Eigen::Matrix<S, Eigen::Dynamic, 1>;

// A Linear layer (or bias-free matrix) inside a ParamSet; W is [out, in] row-major as stored.
struct Lin {
  int w = -1, b = -1;
  int out = 0, in = 0;
};

template <class S>
Eigen::Map<const MatR<S>> W(const ParamSet<S>& ps, const Lin& l) {
  return Eigen::Map<const MatR<S>>(ps[static_cast<std::size_t>(l.w)].value.data(), l.out, l.in);
}
template <class S>
Eigen::Map<MatR<S>> gW(ParamSet<S>& ps, const Lin& l) {
  return Eigen::Map<MatR<S>>(ps[static_cast<std::size_t>(l.w)].grad.data(), l.out, l.in);
}
template <class S>
Eigen::Map<const Vec<S>> bvec(const ParamSet<S>& ps, int idx, int n) {
  return Eigen::Map<const Vec<S>>(ps[static_cast<std::size_t>(idx)].value.data(), n);
}
template <class S>
Eigen::Map<Vec<S>> gvec(ParamSet<S>& ps, int idx, int n) {
  return Eigen::Map<Vec<S>>(ps[static_cast<std::size_t>(idx)].grad.data(), n);
}

// y = W x + b for every column of x.
template <class S, class X, class Y>
void linear(const ParamSet<S>& ps, const Lin& l, const X& x, Y&& y) {
  y.noalias() = W(ps, l) * x;
  if (l.b >= 0) y.colwise() += bvec(ps, l.b, l.out);
}

// Sum over the columns, added column by column: the same order whatever the storage, offset or alignment.
// (Eigen's rowwise().sum() peels and reorders by alignment, so a reused scratch buffer could change the last
// bits and make a resumed run differ from an uninterrupted one.)
template <class M>
Vec<typename M::Scalar> row_sums(const M& m) {
  Vec<typename M::Scalar> s = Vec<typename M::Scalar>::Zero(m.rows());
  for (Eigen::Index j = 0; j < m.cols(); ++j) s += m.col(j);
  return s;
}

// Accumulates the parameter gradients of y = W x + b given gy; x and gy have the same columns.
template <class S, class X, class G>
void linear_grad_params(ParamSet<S>& ps, const Lin& l, const X& x, const G& gy) {
  gW(ps, l).noalias() += gy * x.transpose();
  if (l.b >= 0) gvec(ps, l.b, l.out).noalias() += row_sums(gy);
}

// Spike functions (README §3): R fires on v > 0.5, S and G on v >= 0.
enum class Spike { R, S, G };

template <class S>
inline S fire(Spike k, S v) {
  if (k == Spike::R) return v > S(0.5) ? S(1) : S(0);
  return v >= S(0) ? S(1) : S(0);
}

template <class S>
inline S surrogate(Spike k, S v) {
  switch (k) {
    case Spike::R:
      return std::abs(v - S(0.5)) < S(0.5) ? S(1) : S(0);
    case Spike::S: {
      const S sg = S(1) / (S(1) + std::exp(-S(4) * v));
      return S(4) * sg * (S(1) - sg);
    }
    case Spike::G:
    default: {
      const S a = S(2) * v;
      return S(1.1283791670955126) * std::exp(-(a * a));  // 2/sqrt(pi)
    }
  }
}

// One time step of a reset neuron on contiguous arrays: v <- lam * v_prev * (1 - s_prev) + c; s = fire(v).
// `first` means v_prev = s_prev = 0. v, s may be the step-t block of a [F x T*P] cache.
template <class S>
inline void neuron_step(Spike k, S lam, bool first, const S* v_prev, const S* s_prev, const S* c, S* v, S* s,
                        std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    const S vv =
        first ? c[i] : (lam == S(1) ? v_prev[i] * (S(1) - s_prev[i]) : lam * v_prev[i] * (S(1) - s_prev[i])) + c[i];
    v[i] = vv;
    s[i] = fire(k, vv);
  }
}

// A buffer aligned like Eigen's own matrices (EIGEN_MAX_ALIGN_BYTES).
template <class S>
using AlignedBuffer = std::vector<S, Eigen::aligned_allocator<S>>;

// out[i] = surrogate(k, v[i]) for n values, with Eigen's vectorised exp (std::exp in a loop is scalar: the
// surrogate was most of neuron_backward's time). Agrees with surrogate() to a few ulp.
// out must be aligned like an Eigen matrix: into an unaligned buffer Eigen computes the first elements up to the
// alignment boundary with the scalar std::exp, whose bits differ from the vector exp's, so the result would depend
// on where the allocator put the buffer (it made two-thread training non-reproducible in AVX-512 builds).
template <class S>
void surrogates(Spike k, const S* v, S* out, std::size_t n) {
  using A = Eigen::Array<S, Eigen::Dynamic, 1>;
  if (reinterpret_cast<std::uintptr_t>(out) % EIGEN_MAX_ALIGN_BYTES != 0) {
    throw std::logic_error("snn::detail::surrogates: the output buffer is not aligned to EIGEN_MAX_ALIGN_BYTES");
  }
  const Eigen::Map<const A> x(v, static_cast<Eigen::Index>(n));
  Eigen::Map<A, Eigen::AlignedMax> y(out, static_cast<Eigen::Index>(n));
  switch (k) {
    case Spike::R:
      y = ((x - S(0.5)).abs() < S(0.5)).template cast<S>();
      break;
    case Spike::S:
      y = S(1) / (S(1) + (S(-4) * x).exp());
      y = S(4) * y * (S(1) - y);
      break;
    case Spike::G:
    default:
      y = S(1.1283791670955126) * (-(S(2) * x).square()).exp();  // 2/sqrt(pi)
      break;
  }
}

// Backward through time of a reset neuron (surrogate gradients, differentiated reset) on raw arrays holding
// T consecutive steps of n values each. g: in = dL/ds_t from downstream layers at step t; out = dL/dc_t.
template <class S>
void neuron_backward(Spike k, S lam, int T, std::size_t n, const S* v, const S* s, S* g) {
  // Scratch reused across calls: large first-touch allocations cost more than the scan itself.
  thread_local AlignedBuffer<S> gv_next, sg;
  gv_next.resize(n);
  sg.resize(n);
  S* gn = gv_next.data();
  S* su = sg.data();
  for (int t = T - 1; t >= 0; --t) {
    const S* vt = v + static_cast<std::size_t>(t) * n;
    const S* st = s + static_cast<std::size_t>(t) * n;
    S* gt = g + static_cast<std::size_t>(t) * n;
    surrogates(k, vt, su, n);
    if (t == T - 1) {
      for (std::size_t i = 0; i < n; ++i) {
        const S gv = gt[i] * su[i];
        gt[i] = gv;
        gn[i] = gv;
      }
    } else {
      for (std::size_t i = 0; i < n; ++i) {
        const S gs = gt[i] + gn[i] * (-lam * vt[i]);
        const S gv = gn[i] * (lam * (S(1) - st[i])) + gs * su[i];
        gt[i] = gv;
        gn[i] = gv;
      }
    }
  }
}

// The same on [F x T*cols] caches.
template <class S>
void neuron_backward(Spike k, S lam, int T, const Mat<S>& v, const Mat<S>& s, Mat<S>& g) {
  const std::size_t n = static_cast<std::size_t>(v.rows()) * static_cast<std::size_t>(v.cols() / T);
  neuron_backward(k, lam, T, n, v.data(), s.data(), g.data());
}

}  // namespace casrl::snn::detail
