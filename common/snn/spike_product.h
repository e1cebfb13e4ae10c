#pragma once
// Y = X·W for layer inputs X that are binary spikes (or small counts) — the kernel behind FastActor's batched
// decisions: all positions of all agents and all time steps of a layer in one pass over the weights.
//
// Two kernels, one result. Both add the terms of every output in ascending input order, one rounding each
// (fma(x, w, acc) with x = 1 is acc + w, with x = 0 it is acc), so the dense kernel (every input, FMA with the
// 0/1 value) and the sparse one (the weight rows of the active inputs only) give the same bits, and a row's
// result never depends on what else is in the batch. Which one runs is chosen per product by measured density.
#include <cstddef>
#include <new>
#include <vector>

namespace casrl::snn {

// Cache-line (64-byte) aligned storage, for whole-register loads of 512-bit vectors.
template <class T>
struct CacheAligned {
  using value_type = T;
  CacheAligned() = default;
  template <class U>
  CacheAligned(const CacheAligned<U>&) {}  // NOLINT: allocator conversion
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64))); }
  void deallocate(T* p, std::size_t) { ::operator delete(p, std::align_val_t(64)); }
  bool operator==(const CacheAligned&) const { return true; }
};
template <class T>
using AlignedVector = std::vector<T, CacheAligned<T>>;

// W^T of a Linear layer in panels of kPanel output columns: panel p holds, for every input k, the weights of
// outputs p*kPanel .. p*kPanel+kPanel-1 contiguously (zero-padded), so a product streams one cache-resident panel
// for all rows.
class SpikeWeights {
 public:
  static constexpr int kPanel = 64;

  // w: [out_total][in] row-major (a Linear weight); takes outputs row0 .. row0+out-1; bias: [out_total] or null.
  void assign(const float* w, int in, int row0, int out, const float* bias);
  int in() const { return in_; }
  int out() const { return out_; }
  int panels() const { return panels_; }
  const float* panel(int p) const { return w_.data() + static_cast<std::size_t>(p) * static_cast<std::size_t>(in_) * kPanel; }
  const float* bias() const { return b_.data(); }  // [panels * kPanel], zero-padded (zeros when there is no bias)

 private:
  int in_ = 0, out_ = 0, panels_ = 0;
  AlignedVector<float> w_;
  AlignedVector<float> b_;
};

enum class ProductKernel { kAuto, kSparse, kDense };
enum class ProductInit { kZero, kBias, kAccumulate };  // start each output at 0, at the bias, or at Y's value

// Inputs at or above this fraction of nonzeros take the dense kernel under kAuto (measured on this machine,
// see docs/benchmarks.md: the two meet near 0.3-0.4 of the inputs active at the paper widths).
inline constexpr double kDenseDensity = 0.35;

// The active inputs of the rows of X, gathered once and used by every product with that input; also decides the
// kernel (dense when kDense, or kAuto and at least kDenseDensity of the inputs are nonzero). X must stay alive.
class SpikeInput {
 public:
  // rows == nullptr: rows 0 .. n_rows-1. binary: X holds only 0 and 1.
  void gather(const float* X, int ldx, int width, const int* rows, int n_rows, bool binary, ProductKernel kernel);
  int rows() const { return n_rows_; }
  int row(int j) const { return rows_[j]; }  // the X / Y row of list entry j
  int width() const { return width_; }
  bool dense() const { return dense_; }
  bool binary() const { return binary_; }
  const float* x() const { return x_; }
  int ldx() const { return ldx_; }
  const int* start() const { return start_.data(); }
  const int* idx() const { return idx_.data(); }
  const float* val() const { return val_.data(); }

 private:
  const float* x_ = nullptr;
  const int* rows_ = nullptr;
  int ldx_ = 0, width_ = 0, n_rows_ = 0;
  bool binary_ = true, dense_ = false;
  std::vector<int> all_rows_, start_, idx_;
  std::vector<float> val_;
};

struct SpikeProductScratch {
  SpikeInput in;
  long long dense_calls = 0, sparse_calls = 0;  // how often each kernel ran (for tests and profiling)
};

// Whether the kernels use 512-bit registers (default: when the CPU has AVX-512F). Same bits either way; tests turn
// it off to compare. Returns the setting now in force.
bool set_spike_product_avx512(bool on);

// For the entries j of `sub` (sub == nullptr: every entry of in's row list), row r = in.row(j):
// Y[r][o] = init + sum_k X[r][k] W[k][o] (+ sum_k X2[r][k] W2[k][o] when w2 is given), k ascending, term 1 first.
// in2 must list the same rows as in. Y: row r at Y + r*ldy, width w.out().
void spike_product(const SpikeWeights& w, const SpikeInput& in, ProductInit init, float* Y, int ldy,
                   const SpikeWeights* w2 = nullptr, const SpikeInput* in2 = nullptr, const int* sub = nullptr,
                   int n_sub = 0);

// One product on an input gathered into s.in: for every listed row r (rows == nullptr: r = 0 .. R-1),
// Y[r][o] = init + sum_k X[r][k] W[k][o], k ascending.
// X: row r at X + r*ldx, width w.in(); Y: row r at Y + r*ldy, width w.out(). binary: X holds only 0 and 1.
void spike_product(const SpikeWeights& w, const float* X, int ldx, const int* rows, int n_rows, ProductInit init,
                   float* Y, int ldy, ProductKernel kernel, bool binary, SpikeProductScratch& s);

// The weight gradient of Y = X·W for a binary X gathered sparse into `in`: for every listed row r (ascending) and
// active input k of that row, gW[o][k] += D[r][o] for o < out — dL/dW^T = X^T D as sums of gradient rows over the
// active inputs only. D: row r at D + r*ldd. gW: [out][in.width()] row-major (a Linear weight's gradient). Each
// gW entry gets one rounding: the sum over the rows is formed first (rows ascending), then added. acc: scratch.
void spike_outer_accumulate(const SpikeInput& in, const float* D, int ldd, int out, float* gW, AlignedVector<float>& acc);

}  // namespace casrl::snn
