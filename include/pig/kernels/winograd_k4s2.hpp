// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// WinogradK4S2<S, H, W, C, Cf>: the kernel-4, stride-2 SAME convolution of
/// conv2d.hpp from an (H, W, C) image to its (H/2, W/2, Cf) feature map, as a
/// Winograd F(2x2, 2x2) product, with its two adjoints (input and kernel
/// gradients). Conv2D and ConvTranspose2D (its adjoint) use it where it pays.
///
/// Why it is exact. Write the padded image in space-to-depth form
///
///     X'[u, v, (py*2 + px)*C + c] = x[2u-1+py, 2v-1+px, c]     u <= H/2, v <= W/2
///
/// (zero outside the image). Then kernel tap (kh, kw) = (2a+py, 2b+px), and
///
///     y[i, j] = sum_{a,b in {0,1}} W'_ab X'[i+a, j+b],   W'_ab[o, (py*2+px)*C + c] = w[o, (kh*4+kw)*C + c]
///
/// is a stride-1 2x2 convolution with 4C input channels. Its Winograd form
/// (Lavin & Gray 2016) on 2x2 output tiles, with input tiles of 3x3, is
///
///     Y_tile = A^T [ sum_c' U[., c'] (.) V[c', .] ] A,   U = G g G^T,  V = B^T D B
///
///     B^T = | 1 -1  0 |     G = | 1 0 |     A^T = | 1 1 0 |
///           | 0  1  0 |         | 1 1 |           | 0 1 1 |
///           | 0 -1  1 |         | 0 1 |
///
/// so each of the 9 points xi of the 3x3 transform domain is one GEMM
/// M_xi (Cf x tiles) = U_xi (Cf x 4C) V_xi (4C x tiles). Per output pixel and
/// channel pair that is 9/4 multiply-adds instead of the direct 16/4 per
/// space-to-depth channel: 9/16 of im2col's GEMM work. Every transform
/// coefficient is 0 or +-1, so the transforms add and subtract only and the
/// result differs from im2col's by rounding (a few ulps of the operands' size).
///
/// The adjoints are the transposed transforms (gradients.md §5):
///
///     dM = A dY A^T          (each 2x2 output-gradient tile to 3x3)
///     dV_xi = U_xi^T dM_xi    dD = B dV B^T, added back onto the overlapping input tiles
///     dU_xi += dM_xi V_xi^T   dg = G^T dU G
///
/// Layout of the scratch for a block of N images, tiles in (ti, tj) order per
/// image: V (9 blocks of 4C x T N), M (9 blocks of Cf x T N) and U (9 blocks of
/// Cf x 4C), each block column-major: point xi's GEMM operands are contiguous.
/// The kernel w is read (and its gradient written) through any (Cf x 16C)
/// expression: Conv2D's Params::w, or ConvTranspose2D's transposed.

#include <Eigen/Core>
#include <cstddef>

#include "pig/kernels/dispatch.hpp"
#include "pig/kernels/gemm.hpp"
#include "pig/core/tensor.hpp"

namespace pig::nn::detail {

template <class S, int H, int W, int C, int Cf>
struct WinogradK4S2 {
  static constexpr int Ho = H / 2, Wo = W / 2;
  static constexpr int TH = Ho / 2, TW = Wo / 2, T = TH * TW;  ///< 2x2 output tiles per image
  static constexpr int C4 = 4 * C;                             ///< space-to-depth channels
  /// 2x2 output tiles need even output sizes. Whether a call takes this form
  /// is the dispatch table's choice (kernels/dispatch.hpp, K4S2Choice).
  static constexpr bool applicable = pig::dispatch::winograd_applicable(H, W);
  static constexpr int kernel_size = 9 * Cf * C4;  ///< U (or dU)
  static constexpr int v_per_image = 9 * C4 * T;
  static constexpr int m_per_image = 9 * Cf * T;

  /// The scratch of one block of Nb images: U and dU, V, M.
  template <int Nb>
  struct Scratch {
    using Scalar = S;
    Tensor<S, kernel_size> u, du;  // the transformed kernel and its gradient
    Tensor<S, v_per_image, Nb> v;  // transformed image-side tiles
    Tensor<S, m_per_image, Nb> m;  // transformed feature-side tiles
    template <class F>
    void each(F&& f) {
      f("u", u);
      f("du", du);
      f("v", v);
      f("m", m);
    }
  };

  using UBlock = Eigen::Map<Eigen::Matrix<S, Cf, C4>>;
  using CUBlock = Eigen::Map<const Eigen::Matrix<S, Cf, C4>>;
  using Vec = Eigen::Matrix<S, C4, 1>;
  using FVec = Eigen::Matrix<S, Cf, 1>;

  /// U = G g G^T for every (o, c') from the (Cf x 16C) kernel w.
  template <class Wd>
  static void transform_kernel(const Eigen::MatrixBase<Wd>& w, S* U) {
    static_assert(Wd::RowsAtCompileTime == Cf && Wd::ColsAtCompileTime == 16 * C,
                  "WinogradK4S2: the kernel must be (Cf x 16C).");
    for (int py = 0; py < 2; ++py)
      for (int px = 0; px < 2; ++px)
        for (int c = 0; c < C; ++c) {
          const int cp = (py * 2 + px) * C + c;
          auto tap = [&](int a, int b) { return w.col(((2 * a + py) * 4 + 2 * b + px) * C + c); };
          spread(FVec(tap(0, 0)), FVec(tap(0, 1)), FVec(tap(1, 0)), FVec(tap(1, 1)),
                 [&](int xi) { return UBlock(U + static_cast<std::ptrdiff_t>(xi) * Cf * C4).col(cp); });
        }
  }

  /// dw (Cf x 16C) += G^T dU G (the adjoint of transform_kernel).
  template <class DWd>
  static void kernel_adjoint_add(const S* dU, const Eigen::MatrixBase<DWd>& dw_) {
    auto& dw = pig::out(dw_);
    for (int py = 0; py < 2; ++py)
      for (int px = 0; px < 2; ++px)
        for (int c = 0; c < C; ++c) {
          const int cp = (py * 2 + px) * C + c;
          auto tap = [&](int a, int b) { return dw.col(((2 * a + py) * 4 + 2 * b + px) * C + c); };
          FVec e00, e01, e10, e11;
          contract([&](int xi) { return CUBlock(dU + static_cast<std::ptrdiff_t>(xi) * Cf * C4).col(cp); }, e00, e01,
                   e10, e11);
          tap(0, 0) += e00;
          tap(0, 1) += e01;
          tap(1, 0) += e10;
          tap(1, 1) += e11;
        }
  }

  /// V = B^T D B for every tile of N images (x: image n at x + n * x_stride):
  /// in chunks of channels where C allows (transform_input_chunked), else
  /// tile by tile.
  template <int N>
  static void transform_input(const S* x, std::ptrdiff_t x_stride, S* V) {
    if constexpr (C % kChunk == 0)
      transform_input_chunked<N>(x, x_stride, V);
    else
      transform_input_tiles<N>(x, x_stride, V);
  }

  /// transform_input, a whole tile (9 x 4C inputs) at a time.
  template <int N>
  static void transform_input_tiles(const S* x, std::ptrdiff_t x_stride, S* V) {
    constexpr std::ptrdiff_t blk = static_cast<std::ptrdiff_t>(C4) * T * N;
    for (int n = 0; n < N; ++n) {
      const S* img = x + n * x_stride;
      for (int ti = 0; ti < TH; ++ti)
        for (int tj = 0; tj < TW; ++tj) {
          Vec d[3][3];
          for (int p = 0; p < 3; ++p)
            for (int q = 0; q < 3; ++q) gather(img, 2 * ti + p, 2 * tj + q, d[p][q]);
          // Rows (p), then columns (q): t0 = d0 - d1, t1 = d1, t2 = d2 - d1.
          Vec t[3][3];
          for (int q = 0; q < 3; ++q) {
            t[0][q] = d[0][q] - d[1][q];
            t[1][q] = d[1][q];
            t[2][q] = d[2][q] - d[1][q];
          }
          S* col = V + (static_cast<std::ptrdiff_t>(n) * T + ti * TW + tj) * C4;
          for (int r = 0; r < 3; ++r) {
            Eigen::Map<Vec>(col + (3 * r + 0) * blk) = t[r][0] - t[r][1];
            Eigen::Map<Vec>(col + (3 * r + 1) * blk) = t[r][1];
            Eigen::Map<Vec>(col + (3 * r + 2) * blk) = t[r][2] - t[r][1];
          }
        }
    }
  }

  /// Channels per pass of transform_input_chunked: one 16-float vector.
  static constexpr int kChunk = 16;

  /// transform_input, kChunk channels of one (py, px) block at a time (C a
  /// multiple of kChunk): the nine inputs and nine outputs of a tile's chunk
  /// stay in registers, where transform_input_tiles moves its 9 x 4C inputs
  /// and 9 x 4C intermediates through the stack. Each entry is the same
  /// expression of the same inputs, so V is the same, bit for bit
  /// (tests/conv/test_conv_layers.cpp); at batch 1 it is faster on the Small
  /// encoder's stages 1-3 (docs/perf-log.md, "the first stage without im2col").
  template <int N>
  static void transform_input_chunked(const S* x, std::ptrdiff_t x_stride, S* V) {
    using Chunk = Eigen::Array<S, kChunk, 1>;
    constexpr std::ptrdiff_t blk = static_cast<std::ptrdiff_t>(C4) * T * N;
    for (int n = 0; n < N; ++n) {
      const S* img = x + n * x_stride;
      for (int ti = 0; ti < TH; ++ti)
        for (int tj = 0; tj < TW; ++tj) {
          S* col = V + (static_cast<std::ptrdiff_t>(n) * T + ti * TW + tj) * C4;
          for (int py = 0; py < 2; ++py)
            for (int px = 0; px < 2; ++px) {
              // D[p][q] of this (py, px) block: pixel (2(2ti+p)-1+py, 2(2tj+q)-1+px), or 0 outside.
              const S* at[3][3];
              for (int p = 0; p < 3; ++p)
                for (int q = 0; q < 3; ++q) {
                  const int h = 2 * (2 * ti + p) - 1 + py, w = 2 * (2 * tj + q) - 1 + px;
                  at[p][q] = h < 0 || h >= H || w < 0 || w >= W
                                 ? nullptr
                                 : img + (static_cast<std::ptrdiff_t>(h) * W + w) * C;
                }
              for (int c0 = 0; c0 < C; c0 += kChunk) {
                Chunk d[3][3];
                for (int p = 0; p < 3; ++p)
                  for (int q = 0; q < 3; ++q)
                    d[p][q] = at[p][q] == nullptr ? Chunk::Zero() : Chunk(Eigen::Map<const Chunk>(at[p][q] + c0));
                // Rows, then columns, as in transform_input_tiles.
                Chunk t[3][3];
                for (int q = 0; q < 3; ++q) {
                  t[0][q] = d[0][q] - d[1][q];
                  t[1][q] = d[1][q];
                  t[2][q] = d[2][q] - d[1][q];
                }
                S* out = col + (py * 2 + px) * C + c0;
                for (int r = 0; r < 3; ++r) {
                  Eigen::Map<Chunk>(out + (3 * r + 0) * blk) = t[r][0] - t[r][1];
                  Eigen::Map<Chunk>(out + (3 * r + 1) * blk) = t[r][1];
                  Eigen::Map<Chunk>(out + (3 * r + 2) * blk) = t[r][2] - t[r][1];
                }
              }
            }
        }
    }
  }

  /// dx += B dV B^T of every tile, added onto the pixels the tiles read
  /// (the adjoint of transform_input; padding drops).
  template <int N>
  static void input_adjoint_add(const S* dV, S* dx, std::ptrdiff_t dx_stride) {
    constexpr std::ptrdiff_t blk = static_cast<std::ptrdiff_t>(C4) * T * N;
    for (int n = 0; n < N; ++n) {
      S* img = dx + n * dx_stride;
      for (int ti = 0; ti < TH; ++ti)
        for (int tj = 0; tj < TW; ++tj) {
          const S* col = dV + (static_cast<std::ptrdiff_t>(n) * T + ti * TW + tj) * C4;
          // Columns (s -> q), then rows (r -> p): e0 = v0, e1 = v1 - v0 - v2, e2 = v2.
          Vec e[3][3];
          for (int r = 0; r < 3; ++r) {
            const Eigen::Map<const Vec> v0(col + (3 * r + 0) * blk), v1(col + (3 * r + 1) * blk),
                v2(col + (3 * r + 2) * blk);
            e[r][0] = v0;
            e[r][1] = v1 - v0 - v2;
            e[r][2] = v2;
          }
          for (int q = 0; q < 3; ++q) {
            scatter_add(img, 2 * ti + 0, 2 * tj + q, e[0][q]);
            scatter_add(img, 2 * ti + 1, 2 * tj + q, Vec(e[1][q] - e[0][q] - e[2][q]));
            scatter_add(img, 2 * ti + 2, 2 * tj + q, e[2][q]);
          }
        }
    }
  }

  /// y = A^T M A of every tile (or y += when Accumulate), y: image n at y + n * y_stride.
  template <int N, bool Accumulate>
  static void transform_output(const S* M, S* y, std::ptrdiff_t y_stride) {
    constexpr std::ptrdiff_t blk = static_cast<std::ptrdiff_t>(Cf) * T * N;
    for (int n = 0; n < N; ++n) {
      S* img = y + n * y_stride;
      for (int ti = 0; ti < TH; ++ti)
        for (int tj = 0; tj < TW; ++tj) {
          const S* col = M + (static_cast<std::ptrdiff_t>(n) * T + ti * TW + tj) * Cf;
          FVec e00, e01, e10, e11;
          contract([&](int xi) { return Eigen::Map<const FVec>(col + xi * blk); }, e00, e01, e10, e11);
          put<Accumulate>(img, 2 * ti, 2 * tj, e00);
          put<Accumulate>(img, 2 * ti, 2 * tj + 1, e01);
          put<Accumulate>(img, 2 * ti + 1, 2 * tj, e10);
          put<Accumulate>(img, 2 * ti + 1, 2 * tj + 1, e11);
        }
    }
  }

  /// dM = A dY A^T of every tile (the adjoint of transform_output).
  template <int N>
  static void output_adjoint(const S* dy, std::ptrdiff_t dy_stride, S* dM) {
    constexpr std::ptrdiff_t blk = static_cast<std::ptrdiff_t>(Cf) * T * N;
    for (int n = 0; n < N; ++n) {
      const S* img = dy + n * dy_stride;
      for (int ti = 0; ti < TH; ++ti)
        for (int tj = 0; tj < TW; ++tj) {
          auto at = [&](int i, int j) {
            return Eigen::Map<const FVec>(img + (static_cast<std::ptrdiff_t>(i) * Wo + j) * Cf);
          };
          S* col = dM + (static_cast<std::ptrdiff_t>(n) * T + ti * TW + tj) * Cf;
          spread(FVec(at(2 * ti, 2 * tj)), FVec(at(2 * ti, 2 * tj + 1)), FVec(at(2 * ti + 1, 2 * tj)),
                 FVec(at(2 * ti + 1, 2 * tj + 1)), [&](int xi) { return Eigen::Map<FVec>(col + xi * blk); });
        }
    }
  }

  /// The 9 point GEMMs of a block of N images.
  /// forward: M_xi = U_xi V_xi.
  template <int N>
  static void multiply(const S* U, const S* V, S* M) {
    for (int xi = 0; xi < 9; ++xi)
      gemm(Eigen::Map<Eigen::Matrix<S, Cf, T * N>>(M + xi * std::ptrdiff_t(Cf) * T * N),
           CUBlock(U + xi * std::ptrdiff_t(Cf) * C4),
           Eigen::Map<const Eigen::Matrix<S, C4, T * N>>(V + xi * std::ptrdiff_t(C4) * T * N));
  }
  /// The forward's 9 point kernels U_xi packed for products with T Nb tile
  /// columns (pig::PackedLhs), once per call rather than once per block.
  template <int Nb>
  using PackedU = PackedLhs<S, Cf, C4, T * Nb>;
  template <int Nb>
  static constexpr int packed_kernel_size = 9 * PackedU<Nb>::size;
  /// Up (packed_kernel_size<Nb>) = U packed point by point.
  template <int Nb>
  static void pack_kernel(const S* U, S* Up) {
    for (int xi = 0; xi < 9; ++xi)
      PackedU<Nb>::pack(CUBlock(U + xi * std::ptrdiff_t(Cf) * C4), Up + xi * std::ptrdiff_t(PackedU<Nb>::size));
  }
  /// multiply() from pack_kernel<Nb>'s Up, for a block of N <= Nb images:
  /// the same floats as multiply() when N == Nb.
  template <int Nb, int N>
  static void multiply_packed(const S* Up, const S* V, S* M) {
    for (int xi = 0; xi < 9; ++xi)
      PackedU<Nb>::product(Eigen::Map<Eigen::Matrix<S, Cf, T * N>>(M + xi * std::ptrdiff_t(Cf) * T * N),
                           Up + xi * std::ptrdiff_t(PackedU<Nb>::size),
                           Eigen::Map<const Eigen::Matrix<S, C4, T * N>>(V + xi * std::ptrdiff_t(C4) * T * N));
  }
  /// input adjoint: dV_xi = U_xi^T dM_xi.
  template <int N>
  static void multiply_adjoint(const S* U, const S* dM, S* dV) {
    for (int xi = 0; xi < 9; ++xi)
      gemm(Eigen::Map<Eigen::Matrix<S, C4, T * N>>(dV + xi * std::ptrdiff_t(C4) * T * N),
           CUBlock(U + xi * std::ptrdiff_t(Cf) * C4).transpose(),
           Eigen::Map<const Eigen::Matrix<S, Cf, T * N>>(dM + xi * std::ptrdiff_t(Cf) * T * N));
  }
  /// kernel adjoint: dU_xi += dM_xi V_xi^T.
  template <int N>
  static void multiply_kernel_grad(const S* dM, const S* V, S* dU) {
    for (int xi = 0; xi < 9; ++xi)
      gemm(UBlock(dU + xi * std::ptrdiff_t(Cf) * C4),
           Eigen::Map<const Eigen::Matrix<S, Cf, T * N>>(dM + xi * std::ptrdiff_t(Cf) * T * N),
           Eigen::Map<const Eigen::Matrix<S, C4, T * N>>(V + xi * std::ptrdiff_t(C4) * T * N).transpose(), S(1),
           S(1));
  }

 private:
  // G = A = [1 0; 1 1; 0 1]: the kernel transform G g G^T and the output
  // adjoint A dY A^T are one map from 2x2 to 3x3 (spread), and the output
  // transform A^T M A and the kernel adjoint G^T dU G its transpose (contract).
  template <class At>
  static void spread(const FVec& x00, const FVec& x01, const FVec& x10, const FVec& x11, At&& at) {
    at(0) = x00;
    at(1) = x00 + x01;
    at(2) = x01;
    at(3) = x00 + x10;
    at(4) = (x00 + x01) + (x10 + x11);
    at(5) = x01 + x11;
    at(6) = x10;
    at(7) = x10 + x11;
    at(8) = x11;
  }
  template <class At>
  static void contract(At&& m, FVec& e00, FVec& e01, FVec& e10, FVec& e11) {
    const FVec m1 = m(1), m3 = m(3), m4 = m(4), m5 = m(5), m7 = m(7);
    e00 = (m(0) + m1) + (m3 + m4);
    e01 = (m1 + m(2)) + (m4 + m5);
    e10 = (m3 + m4) + (m(6) + m7);
    e11 = (m4 + m5) + (m7 + m(8));
  }

  /// d = X'[u, v]: input rows 2u-1 and 2u, columns 2v-1 and 2v (zero outside).
  static void gather(const S* img, int u, int v, Vec& d) {
    for (int py = 0; py < 2; ++py) {
      const int h = 2 * u - 1 + py;
      auto dst = d.template segment<2 * C>(py * 2 * C);
      if (h < 0 || h >= H) {
        dst.setZero();
        continue;
      }
      const S* row = img + static_cast<std::ptrdiff_t>(h) * W * C;
      if (v == 0) {
        dst.template head<C>().setZero();
        dst.template tail<C>() = Eigen::Map<const Eigen::Matrix<S, C, 1>>(row);
      } else if (v == Wo) {
        dst.template head<C>() = Eigen::Map<const Eigen::Matrix<S, C, 1>>(row + (W - 1) * C);
        dst.template tail<C>().setZero();
      } else {
        dst = Eigen::Map<const Eigen::Matrix<S, 2 * C, 1>>(row + (2 * v - 1) * C);
      }
    }
  }
  /// X'[u, v] += e, dropping the padding.
  static void scatter_add(S* img, int u, int v, const Vec& e) {
    for (int py = 0; py < 2; ++py) {
      const int h = 2 * u - 1 + py;
      if (h < 0 || h >= H) continue;
      const auto src = e.template segment<2 * C>(py * 2 * C);
      S* row = img + static_cast<std::ptrdiff_t>(h) * W * C;
      if (v == 0)
        Eigen::Map<Eigen::Matrix<S, C, 1>>(row) += src.template tail<C>();
      else if (v == Wo)
        Eigen::Map<Eigen::Matrix<S, C, 1>>(row + (W - 1) * C) += src.template head<C>();
      else
        Eigen::Map<Eigen::Matrix<S, 2 * C, 1>>(row + (2 * v - 1) * C) += src;
    }
  }
  template <bool Accumulate>
  static void put(S* img, int i, int j, const FVec& e) {
    Eigen::Map<FVec> dst(img + (static_cast<std::ptrdiff_t>(i) * Wo + j) * Cf);
    if constexpr (Accumulate)
      dst += e;
    else
      dst = e;
  }
};

}  // namespace pig::nn::detail
