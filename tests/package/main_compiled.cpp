// Built against the install tree by the "package: compiled consumer" test:
// pig::compiled links (its kernels come from libpig_compiled.a, not from this
// unit, which sees only their declarations) and gives the product a naive
// loop gives, to rounding.
#include <cmath>
#include <cstdio>
#include <pig/pig.hpp>

#if !PIG_COMPILED
#error "pig::compiled must define PIG_COMPILED=1 for its users"
#endif

int main() {
  constexpr int M = 70, K = 90, N = 50;  // large enough for the blocked sgemm path
  alignas(64) static float a[M * K], b[K * N], c[M * N];
  pig::Rng rng(3);
  for (float& v : a) v = static_cast<float>(rng.normal());
  for (float& v : b) v = static_cast<float>(rng.normal());
  using MA = Eigen::Map<Eigen::Matrix<float, M, K>, Eigen::AlignedMax>;
  using MB = Eigen::Map<Eigen::Matrix<float, K, N>, Eigen::AlignedMax>;
  using MC = Eigen::Map<Eigen::Matrix<float, M, N>, Eigen::AlignedMax>;
  MC cm(c);
  pig::gemm(cm, MA(a), MB(b));
  for (int j = 0; j < N; ++j)
    for (int i = 0; i < M; ++i) {
      double s = 0;
      for (int k = 0; k < K; ++k) s += double(a[k * M + i]) * double(b[j * K + k]);
      if (std::abs(s - double(c[j * M + i])) > 1e-4 * (1 + std::abs(s))) {
        std::printf("pig compiled consumer: C(%d, %d) = %g, want %g\n", i, j, double(c[j * M + i]), s);
        return 1;
      }
    }
  std::printf("pig compiled consumer ok\n");
  return 0;
}
