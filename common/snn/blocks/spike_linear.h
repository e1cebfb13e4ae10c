#pragma once
// Training products whose input is 0/1 spikes: y = W x (+ b) and the weight gradient gy x^T as sums of weight rows
// (gradient rows) over the active inputs only, when few inputs are active — the kernels of snn/spike_product, as
// in FastActor's decisions (issue 9). Denser inputs, real-valued inputs and double (the fixtures' reference
// precision) take Eigen's GEMM as before.
#include <type_traits>

#include "snn/blocks/layout.h"
#include "snn/spike_product.h"

namespace casrl::snn::blocks {

// Below this fraction of active inputs the sparse kernels beat Eigen's GEMM in a training step (forward and weight
// gradient, gathering included; `snn_bench --benchmark_filter=BM_SpikeLinear`, docs/benchmarks.md): at widths up
// to 128 the weights stay in L1 and the sums of rows win up to ~70 % active, at 512 up to ~45 %.
inline double train_sparse_density(Eigen::Index width) { return width <= 128 ? 0.6 : 0.4; }

// An input matrix [width x cols] (one column per position and step) and, when it is binary and sparse enough, its
// active inputs gathered once for every product that reads it in forward and backward. The matrix must stay
// unchanged from set() until the last product that uses it.
template <class S>
struct SpikeOperand {
  const Mat<S>* x = nullptr;
  bool sparse = false;
  SpikeInput in;  // gathered only for float

  // x points at a matrix of the block that owns this operand, and `in` into its own buffers: a copy would point
  // at the original's. Networks are not copied (replicas are built afresh).
  SpikeOperand() = default;
  SpikeOperand(const SpikeOperand&) = delete;
  SpikeOperand& operator=(const SpikeOperand&) = delete;

  // max_density: the sparse kernels run below this fraction of active inputs (< 0: train_sparse_density; the
  // benchmark forces either kernel).
  void set(const Mat<S>& m, bool binary, double max_density = -1.0) {
    x = &m;
    sparse = false;
    if constexpr (std::is_same_v<S, float>) {
      if (!binary || m.size() == 0) return;
      const auto active = static_cast<double>((m.array() != 0.0F).count());
      if (max_density < 0.0) max_density = train_sparse_density(m.rows());
      sparse = active < max_density * static_cast<double>(m.size());
      if (sparse) {
        in.gather(m.data(), static_cast<int>(m.rows()), static_cast<int>(m.rows()), nullptr, static_cast<int>(m.cols()),
                  true, ProductKernel::kSparse);
      }
    }
  }
};

// Per block: the products of a block run one after another and share it.
struct SpikeLinearScratch {
  SpikeWeights w;
  AlignedVector<float> acc;
};

// y = W x (+ b), or y += W x when `accumulate` (no bias; y already [out x cols]).
template <class S>
void spike_linear(const ParamSet<S>& ps, const Lin& l, const SpikeOperand<S>& x, Mat<S>& y, bool accumulate,
                  SpikeLinearScratch& s) {
  if constexpr (std::is_same_v<S, float>) {
    if (x.sparse) {
      const float* bias = !accumulate && l.b >= 0 ? ps[uz(l.b)].value.data() : nullptr;
      s.w.assign(ps[uz(l.w)].value.data(), l.in, 0, l.out, bias);
      if (!accumulate) y.resize(l.out, x.x->cols());
      const ProductInit init =
          accumulate ? ProductInit::kAccumulate : (bias != nullptr ? ProductInit::kBias : ProductInit::kZero);
      spike_product(s.w, x.in, init, y.data(), l.out);
      return;
    }
  }
  if (accumulate) {
    y.noalias() += detail::W(ps, l) * *x.x;
  } else {
    detail::linear(ps, l, *x.x, y);
  }
}

// The parameter gradients of y = W x + b given gy (same columns as x): gW += gy x^T, gb += row sums of gy.
template <class S>
void spike_linear_grad(ParamSet<S>& ps, const Lin& l, const SpikeOperand<S>& x, const Mat<S>& gy, SpikeLinearScratch& s) {
  if constexpr (std::is_same_v<S, float>) {
    if (x.sparse) {
      spike_outer_accumulate(x.in, gy.data(), static_cast<int>(gy.rows()), l.out, ps[uz(l.w)].grad.data(), s.acc);
      if (l.b >= 0) detail::gvec(ps, l.b, l.out).noalias() += detail::row_sums(gy);
      return;
    }
  }
  detail::linear_grad_params(ps, l, *x.x, gy);
}

}  // namespace casrl::snn::blocks
