#include "snn/spike_product.h"

#include <algorithm>
#include <cmath>
#include <atomic>
#include <cstring>
#include <stdexcept>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define CASRL_SPIKE_AVX2 1
#endif

namespace casrl::snn {

namespace {

constexpr int kP = SpikeWeights::kPanel;
constexpr int kRowTile = 6;   // dense kernel: rows per register block
constexpr int kColTile = 16;  // dense kernel: columns per register block (2 AVX registers)

std::size_t sz(long long a) { return static_cast<std::size_t>(a); }

// acc (kP floats) = the starting value of row y's outputs in panel p.
void load_init(const SpikeWeights& w, int p, ProductInit init, const float* yrow, float* acc) {
  const int c0 = p * kP, valid = std::min(kP, w.out() - c0);
  switch (init) {
    case ProductInit::kZero: std::fill(acc, acc + kP, 0.0F); break;
    case ProductInit::kBias: std::copy(w.bias() + c0, w.bias() + c0 + kP, acc); break;
    case ProductInit::kAccumulate:
      std::copy(yrow + c0, yrow + c0 + valid, acc);
      std::fill(acc + valid, acc + kP, 0.0F);
      break;
  }
}

void store(const SpikeWeights& w, int p, const float* acc, float* yrow) {
  const int c0 = p * kP, valid = std::min(kP, w.out() - c0);
  std::copy(acc, acc + valid, yrow + c0);
}

// acc[0..kP) += sum over the listed inputs of (val *) panel row idx, in list order.
template <bool kBinary>
void sparse_panel(const float* panel, const int* idx, const float* val, int n, float* acc) {
#ifdef CASRL_SPIKE_AVX2
  __m256 a0 = _mm256_load_ps(acc), a1 = _mm256_load_ps(acc + 8), a2 = _mm256_load_ps(acc + 16),
         a3 = _mm256_load_ps(acc + 24), a4 = _mm256_load_ps(acc + 32), a5 = _mm256_load_ps(acc + 40),
         a6 = _mm256_load_ps(acc + 48), a7 = _mm256_load_ps(acc + 56);
  for (int e = 0; e < n; ++e) {
    const float* r = panel + sz(idx[e]) * kP;
    if constexpr (kBinary) {
      a0 = _mm256_add_ps(a0, _mm256_load_ps(r));
      a1 = _mm256_add_ps(a1, _mm256_load_ps(r + 8));
      a2 = _mm256_add_ps(a2, _mm256_load_ps(r + 16));
      a3 = _mm256_add_ps(a3, _mm256_load_ps(r + 24));
      a4 = _mm256_add_ps(a4, _mm256_load_ps(r + 32));
      a5 = _mm256_add_ps(a5, _mm256_load_ps(r + 40));
      a6 = _mm256_add_ps(a6, _mm256_load_ps(r + 48));
      a7 = _mm256_add_ps(a7, _mm256_load_ps(r + 56));
    } else {
      const __m256 v = _mm256_set1_ps(val[e]);
      a0 = _mm256_fmadd_ps(v, _mm256_load_ps(r), a0);
      a1 = _mm256_fmadd_ps(v, _mm256_load_ps(r + 8), a1);
      a2 = _mm256_fmadd_ps(v, _mm256_load_ps(r + 16), a2);
      a3 = _mm256_fmadd_ps(v, _mm256_load_ps(r + 24), a3);
      a4 = _mm256_fmadd_ps(v, _mm256_load_ps(r + 32), a4);
      a5 = _mm256_fmadd_ps(v, _mm256_load_ps(r + 40), a5);
      a6 = _mm256_fmadd_ps(v, _mm256_load_ps(r + 48), a6);
      a7 = _mm256_fmadd_ps(v, _mm256_load_ps(r + 56), a7);
    }
  }
  _mm256_store_ps(acc, a0);
  _mm256_store_ps(acc + 8, a1);
  _mm256_store_ps(acc + 16, a2);
  _mm256_store_ps(acc + 24, a3);
  _mm256_store_ps(acc + 32, a4);
  _mm256_store_ps(acc + 40, a5);
  _mm256_store_ps(acc + 48, a6);
  _mm256_store_ps(acc + 56, a7);
#else
  for (int e = 0; e < n; ++e) {
    const float* r = panel + sz(idx[e]) * kP;
    for (int j = 0; j < kP; ++j) acc[j] = kBinary ? acc[j] + r[j] : std::fma(val[e], r[j], acc[j]);
  }
#endif
}

// acc[i][0..kColTile) (row stride kP) += sum_k x_i[k] * panel[k][0..kColTile), k ascending, for RT rows.
template <int RT>
void dense_block(const float* panel, const float* const* x, int K, float* acc) {
#ifdef CASRL_SPIKE_AVX2
  __m256 c[RT][2];
#pragma GCC unroll 8
  for (int i = 0; i < RT; ++i) {
    c[i][0] = _mm256_load_ps(acc + sz(i) * kP);
    c[i][1] = _mm256_load_ps(acc + sz(i) * kP + 8);
  }
  for (int k = 0; k < K; ++k) {
    const __m256 w0 = _mm256_load_ps(panel + sz(k) * kP), w1 = _mm256_load_ps(panel + sz(k) * kP + 8);
#pragma GCC unroll 8
    for (int i = 0; i < RT; ++i) {
      const __m256 xb = _mm256_broadcast_ss(x[i] + k);
      c[i][0] = _mm256_fmadd_ps(xb, w0, c[i][0]);
      c[i][1] = _mm256_fmadd_ps(xb, w1, c[i][1]);
    }
  }
#pragma GCC unroll 8
  for (int i = 0; i < RT; ++i) {
    _mm256_store_ps(acc + sz(i) * kP, c[i][0]);
    _mm256_store_ps(acc + sz(i) * kP + 8, c[i][1]);
  }
#else
  for (int k = 0; k < K; ++k) {
    for (int i = 0; i < RT; ++i) {
      for (int j = 0; j < kColTile; ++j) acc[sz(i) * kP + sz(j)] = std::fma(x[i][k], panel[sz(k) * kP + sz(j)], acc[sz(i) * kP + sz(j)]);
    }
  }
#endif
}

#if defined(CASRL_SPIKE_AVX2) && defined(__GNUC__)
// The same sums with 512-bit registers, for CPUs that have them (chosen at run time; IEEE adds lane by lane, so
// the bits equal the AVX2 kernels').
#define CASRL_SPIKE_AVX512 1
std::atomic<bool> g_avx512{__builtin_cpu_supports("avx512f") != 0};
bool has_avx512() { return g_avx512.load(std::memory_order_relaxed); }

template <bool kBinary>
__attribute__((target("avx512f"))) void sparse_panel512(const float* panel, const int* idx, const float* val, int n,
                                                         float* acc) {
  __m512 a0 = _mm512_load_ps(acc), a1 = _mm512_load_ps(acc + 16), a2 = _mm512_load_ps(acc + 32),
         a3 = _mm512_load_ps(acc + 48);
  for (int e = 0; e < n; ++e) {
    const float* r = panel + sz(idx[e]) * kP;
    if constexpr (kBinary) {
      a0 = _mm512_add_ps(a0, _mm512_load_ps(r));
      a1 = _mm512_add_ps(a1, _mm512_load_ps(r + 16));
      a2 = _mm512_add_ps(a2, _mm512_load_ps(r + 32));
      a3 = _mm512_add_ps(a3, _mm512_load_ps(r + 48));
    } else {
      const __m512 v = _mm512_set1_ps(val[e]);
      a0 = _mm512_fmadd_ps(v, _mm512_load_ps(r), a0);
      a1 = _mm512_fmadd_ps(v, _mm512_load_ps(r + 16), a1);
      a2 = _mm512_fmadd_ps(v, _mm512_load_ps(r + 32), a2);
      a3 = _mm512_fmadd_ps(v, _mm512_load_ps(r + 48), a3);
    }
  }
  _mm512_store_ps(acc, a0);
  _mm512_store_ps(acc + 16, a1);
  _mm512_store_ps(acc + 32, a2);
  _mm512_store_ps(acc + 48, a3);
}

// Two rows at once (binary inputs): eight independent add chains hide the add latency; each row still adds its
// inputs in list order.
__attribute__((target("avx512f"))) void sparse_panel512_2(const float* panel, const int* ia, int na, float* acc_a,
                                                           const int* ib, int nb, float* acc_b) {
  __m512 a0 = _mm512_load_ps(acc_a), a1 = _mm512_load_ps(acc_a + 16), a2 = _mm512_load_ps(acc_a + 32),
         a3 = _mm512_load_ps(acc_a + 48);
  __m512 b0 = _mm512_load_ps(acc_b), b1 = _mm512_load_ps(acc_b + 16), b2 = _mm512_load_ps(acc_b + 32),
         b3 = _mm512_load_ps(acc_b + 48);
  const int n = std::min(na, nb);
  int e = 0;
  for (; e < n; ++e) {
    const float* r = panel + sz(ia[e]) * kP;
    const float* q = panel + sz(ib[e]) * kP;
    a0 = _mm512_add_ps(a0, _mm512_load_ps(r));
    b0 = _mm512_add_ps(b0, _mm512_load_ps(q));
    a1 = _mm512_add_ps(a1, _mm512_load_ps(r + 16));
    b1 = _mm512_add_ps(b1, _mm512_load_ps(q + 16));
    a2 = _mm512_add_ps(a2, _mm512_load_ps(r + 32));
    b2 = _mm512_add_ps(b2, _mm512_load_ps(q + 32));
    a3 = _mm512_add_ps(a3, _mm512_load_ps(r + 48));
    b3 = _mm512_add_ps(b3, _mm512_load_ps(q + 48));
  }
  for (int f = e; f < na; ++f) {
    const float* r = panel + sz(ia[f]) * kP;
    a0 = _mm512_add_ps(a0, _mm512_load_ps(r));
    a1 = _mm512_add_ps(a1, _mm512_load_ps(r + 16));
    a2 = _mm512_add_ps(a2, _mm512_load_ps(r + 32));
    a3 = _mm512_add_ps(a3, _mm512_load_ps(r + 48));
  }
  for (int f = e; f < nb; ++f) {
    const float* q = panel + sz(ib[f]) * kP;
    b0 = _mm512_add_ps(b0, _mm512_load_ps(q));
    b1 = _mm512_add_ps(b1, _mm512_load_ps(q + 16));
    b2 = _mm512_add_ps(b2, _mm512_load_ps(q + 32));
    b3 = _mm512_add_ps(b3, _mm512_load_ps(q + 48));
  }
  _mm512_store_ps(acc_a, a0);
  _mm512_store_ps(acc_a + 16, a1);
  _mm512_store_ps(acc_a + 32, a2);
  _mm512_store_ps(acc_a + 48, a3);
  _mm512_store_ps(acc_b, b0);
  _mm512_store_ps(acc_b + 16, b1);
  _mm512_store_ps(acc_b + 32, b2);
  _mm512_store_ps(acc_b + 48, b3);
}

// The nonzeros of x[0..n) as ascending indices (compress of 16 lanes at a time); idx needs n + 16 slots.
__attribute__((target("avx512f"))) int gather_nonzero512(const float* x, int n, int* idx) {
  int k = 0, c = 0;
  const __m512i step = _mm512_set1_epi32(16);
  __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  for (; k + 16 <= n; k += 16) {
    const __mmask16 m = _mm512_cmp_ps_mask(_mm512_loadu_ps(x + k), _mm512_setzero_ps(), _CMP_NEQ_UQ);
    _mm512_storeu_si512(idx + c, _mm512_maskz_compress_epi32(m, iota));
    c += __builtin_popcount(static_cast<unsigned>(m));
    iota = _mm512_add_epi32(iota, step);
  }
  for (; k < n; ++k) {
    if (x[k] != 0.0F) idx[c++] = k;
  }
  return c;
}

// RT rows x 32 columns.
template <int RT>
__attribute__((target("avx512f"))) void dense_block512(const float* panel, const float* const* x, int K, float* acc) {
  __m512 c[RT][2];
#pragma GCC unroll 8
  for (int i = 0; i < RT; ++i) {
    c[i][0] = _mm512_load_ps(acc + sz(i) * kP);
    c[i][1] = _mm512_load_ps(acc + sz(i) * kP + 16);
  }
  for (int k = 0; k < K; ++k) {
    const __m512 w0 = _mm512_load_ps(panel + sz(k) * kP), w1 = _mm512_load_ps(panel + sz(k) * kP + 16);
#pragma GCC unroll 8
    for (int i = 0; i < RT; ++i) {
      const __m512 xb = _mm512_set1_ps(x[i][k]);
      c[i][0] = _mm512_fmadd_ps(xb, w0, c[i][0]);
      c[i][1] = _mm512_fmadd_ps(xb, w1, c[i][1]);
    }
  }
#pragma GCC unroll 8
  for (int i = 0; i < RT; ++i) {
    _mm512_store_ps(acc + sz(i) * kP, c[i][0]);
    _mm512_store_ps(acc + sz(i) * kP + 16, c[i][1]);
  }
}

void dense_rows512(const SpikeWeights& w, int p, const float* const* x, int rt, float* acc) {
  const int valid = std::min(kP, w.out() - p * kP);
  for (int c = 0; c < valid; c += 32) {
    const float* pan = w.panel(p) + c;
    switch (rt) {
      case 1: dense_block512<1>(pan, x, w.in(), acc + c); break;
      case 2: dense_block512<2>(pan, x, w.in(), acc + c); break;
      case 3: dense_block512<3>(pan, x, w.in(), acc + c); break;
      case 4: dense_block512<4>(pan, x, w.in(), acc + c); break;
      case 5: dense_block512<5>(pan, x, w.in(), acc + c); break;
      default: dense_block512<6>(pan, x, w.in(), acc + c); break;
    }
  }
}
#endif

void dense_rows(const SpikeWeights& w, int p, const float* const* x, int rt, float* acc) {
  const int valid = std::min(kP, w.out() - p * kP);
  for (int c = 0; c < valid; c += kColTile) {
    const float* pan = w.panel(p) + c;
    switch (rt) {
      case 1: dense_block<1>(pan, x, w.in(), acc + c); break;
      case 2: dense_block<2>(pan, x, w.in(), acc + c); break;
      case 3: dense_block<3>(pan, x, w.in(), acc + c); break;
      case 4: dense_block<4>(pan, x, w.in(), acc + c); break;
      case 5: dense_block<5>(pan, x, w.in(), acc + c); break;
      default: dense_block<6>(pan, x, w.in(), acc + c); break;
    }
  }
}

// Number of nonzeros of x[0..n).
int count_nonzero(const float* x, int n) {
  int c = 0, k = 0;
#ifdef CASRL_SPIKE_AVX2
  const __m256 zero = _mm256_setzero_ps();
  for (; k + 8 <= n; k += 8) {
    const int m = _mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(x + k), zero, _CMP_NEQ_UQ));
    c += __builtin_popcount(static_cast<unsigned>(m));
  }
#endif
  for (; k < n; ++k) c += x[k] != 0.0F ? 1 : 0;
  return c;
}

// Writes the indices (and, unless binary, the values) of the nonzeros of x[0..n), ascending; returns how many.
int gather_nonzero(const float* x, int n, bool binary, int* idx, float* val) {
  int k = 0, c = 0;
#ifdef CASRL_SPIKE_AVX2
  const __m256 zero = _mm256_setzero_ps();
  for (; k + 8 <= n; k += 8) {
    auto m = static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(x + k), zero, _CMP_NEQ_UQ)));
    while (m != 0) {
      const int j = k + __builtin_ctz(m);
      idx[c] = j;
      if (!binary) val[c] = x[j];
      ++c;
      m &= m - 1;
    }
  }
#endif
  for (; k < n; ++k) {
    if (x[k] != 0.0F) {
      idx[c] = k;
      if (!binary) val[c] = x[k];
      ++c;
    }
  }
  return c;
}

}  // namespace

bool set_spike_product_avx512(bool on) {
#ifdef CASRL_SPIKE_AVX512
  g_avx512.store(on && __builtin_cpu_supports("avx512f") != 0);
  return has_avx512();
#else
  (void)on;
  return false;
#endif
}

void SpikeWeights::assign(const float* w, int in, int row0, int out, const float* bias) {
  in_ = in;
  out_ = out;
  panels_ = (out + kP - 1) / kP;
  w_.assign(sz(panels_) * sz(in) * kP, 0.0F);
  b_.assign(sz(panels_) * kP, 0.0F);
  for (int o = 0; o < out; ++o) {
    float* dst = w_.data() + sz(o / kP) * sz(in) * kP + sz(o % kP);
    const float* src = w + sz(row0 + o) * sz(in);
    for (int k = 0; k < in; ++k) dst[sz(k) * kP] = src[k];
    if (bias != nullptr) b_[sz(o)] = bias[row0 + o];
  }
}

void SpikeInput::gather(const float* X, int ldx, int width, const int* rows, int n_rows, bool binary,
                        ProductKernel kernel) {
  x_ = X;
  ldx_ = ldx;
  width_ = width;
  n_rows_ = std::max(0, n_rows);
  binary_ = binary;
  if (rows == nullptr) {
    if (all_rows_.size() < sz(n_rows_)) {
      const std::size_t old = all_rows_.size();
      all_rows_.resize(sz(n_rows_));
      for (std::size_t r = old; r < all_rows_.size(); ++r) all_rows_[r] = static_cast<int>(r);
    }
    rows = all_rows_.data();
  }
  rows_ = rows;
  dense_ = kernel == ProductKernel::kDense;
  if (kernel == ProductKernel::kAuto) {  // count first: a dense input is never gathered
    long long nnz = 0;
    for (int j = 0; j < n_rows_; ++j) nnz += count_nonzero(X + sz(rows[j]) * sz(ldx), width);
    dense_ = static_cast<double>(nnz) >= kDenseDensity * static_cast<double>(n_rows_) * static_cast<double>(width);
  }
  if (dense_) return;
  start_.resize(sz(n_rows_) + 1);
  if (idx_.size() < sz(n_rows_) * sz(width) + 16) idx_.resize(sz(n_rows_) * sz(width) + 16);  // + compress slack
  if (!binary && val_.size() < sz(n_rows_) * sz(width)) val_.resize(sz(n_rows_) * sz(width));
  start_[0] = 0;
  int used = 0;
  for (int j = 0; j < n_rows_; ++j) {
#ifdef CASRL_SPIKE_AVX512
    if (binary && has_avx512()) {
      used += gather_nonzero512(X + sz(rows[j]) * sz(ldx), width, idx_.data() + used);
      start_[sz(j) + 1] = used;
      continue;
    }
#endif
    used += gather_nonzero(X + sz(rows[j]) * sz(ldx), width, binary, idx_.data() + used,
                           binary ? nullptr : val_.data() + used);
    start_[sz(j) + 1] = used;
  }
}

namespace {

// acc rows i < rt (stride kP) += the term's products for its rows j[0..rt) in panel p.
void accumulate(const SpikeWeights& w, const SpikeInput& in, int p, const int* j, int rt, float* acc, bool wide) {
  if (in.dense()) {
    const float* xr[kRowTile];
    for (int i = 0; i < rt; ++i) xr[i] = in.x() + sz(in.row(j[i])) * sz(in.ldx());
#ifdef CASRL_SPIKE_AVX512
    if (wide) {
      dense_rows512(w, p, xr, rt, acc);
      return;
    }
#endif
    (void)wide;
    dense_rows(w, p, xr, rt, acc);
    return;
  }
  const float* pan = w.panel(p);
  int i = 0;
#ifdef CASRL_SPIKE_AVX512
  if (wide && in.binary()) {
    for (; i + 2 <= rt; i += 2) {
      const int b0 = in.start()[j[i]], n0 = in.start()[j[i] + 1] - b0;
      const int b1 = in.start()[j[i + 1]], n1 = in.start()[j[i + 1] + 1] - b1;
      sparse_panel512_2(pan, in.idx() + b0, n0, acc + sz(i) * kP, in.idx() + b1, n1, acc + sz(i + 1) * kP);
    }
  }
#endif
  for (; i < rt; ++i) {
    const int b = in.start()[j[i]], n = in.start()[j[i] + 1] - b;
    float* a = acc + sz(i) * kP;
#ifdef CASRL_SPIKE_AVX512
    if (wide) {
      if (in.binary()) {
        sparse_panel512<true>(pan, in.idx() + b, nullptr, n, a);
      } else {
        sparse_panel512<false>(pan, in.idx() + b, in.val() + b, n, a);
      }
      continue;
    }
#endif
    if (in.binary()) {
      sparse_panel<true>(pan, in.idx() + b, nullptr, n, a);
    } else {
      sparse_panel<false>(pan, in.idx() + b, in.val() + b, n, a);
    }
  }
}

}  // namespace

void spike_product(const SpikeWeights& w, const SpikeInput& in, ProductInit init, float* Y, int ldy,
                   const SpikeWeights* w2, const SpikeInput* in2, const int* sub, int n_sub) {
  if (w.in() != in.width() || (w2 != nullptr && (in2 == nullptr || w2->in() != in2->width() || w2->out() != w.out() ||
                                                 in2->rows() != in.rows()))) {
    throw std::invalid_argument("spike_product: weights and inputs do not fit");
  }
  if (sub == nullptr) n_sub = in.rows();
  if (n_sub <= 0) return;
  alignas(64) float acc[kRowTile * kP];
  const bool wide = has_avx512();
  int j[kRowTile];
  for (int p = 0; p < w.panels(); ++p) {  // one panel stays in cache for all rows
    for (int j0 = 0; j0 < n_sub; j0 += kRowTile) {
      const int rt = std::min(kRowTile, n_sub - j0);
      for (int i = 0; i < rt; ++i) {
        j[i] = sub == nullptr ? j0 + i : sub[j0 + i];
        load_init(w, p, init, Y + sz(in.row(j[i])) * sz(ldy), acc + sz(i) * kP);
      }
      accumulate(w, in, p, j, rt, acc, wide);
      if (w2 != nullptr) accumulate(*w2, *in2, p, j, rt, acc, wide);
      for (int i = 0; i < rt; ++i) store(w, p, acc + sz(i) * kP, Y + sz(in.row(j[i])) * sz(ldy));
    }
  }
}

void spike_product(const SpikeWeights& w, const float* X, int ldx, const int* rows, int n_rows, ProductInit init,
                   float* Y, int ldy, ProductKernel kernel, bool binary, SpikeProductScratch& s) {
  s.in.gather(X, ldx, w.in(), rows, n_rows, binary, kernel);
  ++(s.in.dense() ? s.dense_calls : s.sparse_calls);
  spike_product(w, s.in, init, Y, ldy);
}

void spike_outer_accumulate(const SpikeInput& in, const float* D, int ldd, int out, float* gW, AlignedVector<float>& acc) {
  if (in.dense() || !in.binary()) throw std::logic_error("spike_outer_accumulate: the input must be binary and gathered sparse");
  const int K = in.width();
  acc.resize(sz(K) * kP);
  for (int p0 = 0; p0 < out; p0 += kP) {
    const int pw = std::min(kP, out - p0);
    std::fill(acc.begin(), acc.end(), 0.0F);
    for (int j = 0; j < in.rows(); ++j) {
      const float* d = D + sz(in.row(j)) * sz(ldd) + sz(p0);
      const int* id = in.idx() + in.start()[j];
      const int n = in.start()[j + 1] - in.start()[j];
#ifdef CASRL_SPIKE_AVX2
      if (pw == kP) {  // the row of D stays in registers while it is added to each active input's accumulator
        const __m256 d0 = _mm256_loadu_ps(d), d1 = _mm256_loadu_ps(d + 8), d2 = _mm256_loadu_ps(d + 16),
                     d3 = _mm256_loadu_ps(d + 24), d4 = _mm256_loadu_ps(d + 32), d5 = _mm256_loadu_ps(d + 40),
                     d6 = _mm256_loadu_ps(d + 48), d7 = _mm256_loadu_ps(d + 56);
        for (int e = 0; e < n; ++e) {
          float* a = acc.data() + sz(id[e]) * kP;
          _mm256_store_ps(a, _mm256_add_ps(_mm256_load_ps(a), d0));
          _mm256_store_ps(a + 8, _mm256_add_ps(_mm256_load_ps(a + 8), d1));
          _mm256_store_ps(a + 16, _mm256_add_ps(_mm256_load_ps(a + 16), d2));
          _mm256_store_ps(a + 24, _mm256_add_ps(_mm256_load_ps(a + 24), d3));
          _mm256_store_ps(a + 32, _mm256_add_ps(_mm256_load_ps(a + 32), d4));
          _mm256_store_ps(a + 40, _mm256_add_ps(_mm256_load_ps(a + 40), d5));
          _mm256_store_ps(a + 48, _mm256_add_ps(_mm256_load_ps(a + 48), d6));
          _mm256_store_ps(a + 56, _mm256_add_ps(_mm256_load_ps(a + 56), d7));
        }
        continue;
      }
#endif
      for (int e = 0; e < n; ++e) {
        float* a = acc.data() + sz(id[e]) * kP;
        for (int o = 0; o < pw; ++o) a[o] += d[o];
      }
    }
    for (int o = 0; o < pw; ++o) {
      float* g = gW + sz(p0 + o) * sz(K);
      for (int k = 0; k < K; ++k) g[k] += acc[sz(k) * kP + sz(o)];
    }
  }
}

}  // namespace casrl::snn
