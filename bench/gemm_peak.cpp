// gemm_peak: Eigen's float GEMM against OpenBLAS's cblas_sgemm at the training shapes (rows x 64 inputs x 64-256
// outputs; the forward X·W and the backward Xᵀ·dY and dY·Wᵀ), one thread, median of 15 calls, in GFLOP/s.
// Not part of the build (the tree does not use BLAS; docs/benchmarks.md, session 11, says why). By hand:
//   apt-get install libopenblas-dev
//   g++ -O2 -march=x86-64-v3 -DNDEBUG -I/usr/include/eigen3 bench/gemm_peak.cpp -o /tmp/gemm_peak -lopenblas
//   (and -march=native for the AVX-512 row)
#include <Eigen/Dense>
#include <cblas.h>
#include <chrono>
#include <cstdio>
#include <vector>
#include <algorithm>
using M = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using C = std::chrono::steady_clock;
template <class F> double med(F f) {
  std::vector<double> t;
  for (int r = 0; r < 15; ++r) { auto a = C::now(); f(); t.push_back(std::chrono::duration<double>(C::now() - a).count()); }
  std::sort(t.begin(), t.end()); return t[7];
}
int main() {
  openblas_set_num_threads(1);
  for (int rows : {3000, 15000}) for (int k : {64}) for (int n : {64, 192, 256}) {
    M X = M::Random(rows, k), W = M::Random(k, n), Y(rows, n), dY = M::Random(rows, n), dW(k, n), dX(rows, k);
    double e1 = med([&] { Y.noalias() = X * W; });
    double b1 = med([&] { cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, rows, n, k, 1.f, X.data(), k, W.data(), n, 0.f, Y.data(), n); });
    double e2 = med([&] { dW.noalias() = X.transpose() * dY; });
    double b2 = med([&] { cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, k, n, rows, 1.f, X.data(), k, dY.data(), n, 0.f, dW.data(), n); });
    double e3 = med([&] { dX.noalias() = dY * W.transpose(); });
    double b3 = med([&] { cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, rows, k, n, 1.f, dY.data(), n, W.data(), n, 0.f, dX.data(), k); });
    double g = 2.0 * rows * k * n / 1e9;
    std::printf("rows %5d k %d n %3d  fwd eigen %.1f blas %.1f GF | XtdY eigen %.1f blas %.1f | dYWt eigen %.1f blas %.1f\n", rows, k, n, g/e1, g/b1, g/e2, g/b2, g/e3, g/b3);
  }
}
