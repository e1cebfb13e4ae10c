#include "snn/spike_product.h"

#include <algorithm>
#include <cmath>
#include <atomic>
#include <cstring>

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

void spike_product(const SpikeWeights& w, const float* X, int ldx, const int* rows, int n_rows, ProductInit init,
                   float* Y, int ldy, ProductKernel kernel, bool binary, SpikeProductScratch& s) {
  if (n_rows <= 0) return;
  if (rows == nullptr) {
    if (s.all_rows.size() < sz(n_rows)) {
      const std::size_t old = s.all_rows.size();
      s.all_rows.resize(sz(n_rows));
      for (std::size_t r = old; r < s.all_rows.size(); ++r) s.all_rows[r] = static_cast<int>(r);
    }
    rows = s.all_rows.data();
  }
  const int K = w.in();
  s.acc.resize(sz(kRowTile) * kP);
  float* acc = s.acc.data();
  bool dense = kernel == ProductKernel::kDense;
  if (kernel == ProductKernel::kAuto) {
    long long nnz = 0;
    for (int j = 0; j < n_rows; ++j) {
      nnz += count_nonzero(X + sz(rows[j]) * sz(ldx), K);
    }
    dense = static_cast<double>(nnz) >= kDenseDensity * static_cast<double>(n_rows) * static_cast<double>(K);
  }
  if (dense) {
    ++s.dense_calls;
    const float* xr[kRowTile];
    for (int p = 0; p < w.panels(); ++p) {  // one panel stays in cache for all rows
      for (int j0 = 0; j0 < n_rows; j0 += kRowTile) {
        const int rt = std::min(kRowTile, n_rows - j0);
        for (int i = 0; i < rt; ++i) xr[i] = X + sz(rows[j0 + i]) * sz(ldx);
        for (int i = 0; i < rt; ++i) load_init(w, p, init, Y + sz(rows[j0 + i]) * sz(ldy), acc + sz(i) * kP);
#ifdef CASRL_SPIKE_AVX512
        if (has_avx512()) {
          dense_rows512(w, p, xr, rt, acc);
        } else {
          dense_rows(w, p, xr, rt, acc);
        }
#else
        dense_rows(w, p, xr, rt, acc);
#endif
        for (int i = 0; i < rt; ++i) store(w, p, acc + sz(i) * kP, Y + sz(rows[j0 + i]) * sz(ldy));
      }
    }
    return;
  }
  ++s.sparse_calls;
  s.start.resize(sz(n_rows) + 1);
  if (s.idx.size() < sz(n_rows) * sz(K)) s.idx.resize(sz(n_rows) * sz(K));
  if (!binary && s.val.size() < sz(n_rows) * sz(K)) s.val.resize(sz(n_rows) * sz(K));
  s.start[0] = 0;
  int used = 0;
  for (int j = 0; j < n_rows; ++j) {
    used += gather_nonzero(X + sz(rows[j]) * sz(ldx), K, binary, s.idx.data() + used, binary ? nullptr : s.val.data() + used);
    s.start[sz(j) + 1] = used;
  }
#ifdef CASRL_SPIKE_AVX512
  const bool wide = has_avx512();
#endif
  for (int p = 0; p < w.panels(); ++p) {
    const float* pan = w.panel(p);
    for (int j = 0; j < n_rows; ++j) {
      float* y = Y + sz(rows[j]) * sz(ldy);
      load_init(w, p, init, y, acc);
      const int b = s.start[sz(j)], n = s.start[sz(j) + 1] - b;
#ifdef CASRL_SPIKE_AVX512
      if (wide) {
        if (binary) {
          sparse_panel512<true>(pan, s.idx.data() + b, nullptr, n, acc);
        } else {
          sparse_panel512<false>(pan, s.idx.data() + b, s.val.data() + b, n, acc);
        }
        store(w, p, acc, y);
        continue;
      }
#endif
      if (binary) {
        sparse_panel<true>(pan, s.idx.data() + b, nullptr, n, acc);
      } else {
        sparse_panel<false>(pan, s.idx.data() + b, s.val.data() + b, n, acc);
      }
      store(w, p, acc, y);
    }
  }
}

}  // namespace casrl::snn
