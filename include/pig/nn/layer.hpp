// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// The layer contract every pig::nn layer follows, and the small pieces the
/// layers share (empty tensor sets, the `skip` tag, weight initialisers).
///
/// THE LAYER CONTRACT (in the spirit of dlib's layers_abstract.h)
/// ================================================================
///
/// A layer is a struct of static functions over compile-time sizes; it holds
/// no state. Everything that has storage is a tensor set (tensor_set.hpp)
/// owned by the caller, usually through `pig::Bound<Set>`:
///
///     struct L {
///       using Scalar = S;
///       static constexpr int in_size  = ...;   // rows of the input
///       static constexpr int out_size = ...;   // rows of the output
///       struct Params;                         // learned tensors
///       struct Grads;                          // same layout as Params
///       template <int B> struct Cache;         // what forward leaves for backward
///       template <int B> struct Workspace;     // backward's scratch
///       static void init(Params&, Rng&, ...);
///       static void forward(p, x, y, cache);
///       static void backward(p, cache, ws, x, y, dy, dx, g);
///     };
///
/// Shapes. Activations are (features x B) column-major: the batch B is the
/// column count, read at compile time from the operand types, so a Dense
/// layer over a batch is one GEMM and a batch of 1 is a GEMV. x, y, dy, dx
/// are any Eigen expressions with those compile-time shapes and direct,
/// unit-inner-stride storage: Tensor maps, blocks of whole columns of them,
/// or fixed-size vectors. Outputs are passed as `const MatrixBase&` and
/// written through pig::out() (Eigen's idiom for writing into a Map or a
/// Block temporary). Sizes are checked by static_assert with a sentence.
///
/// Params / Grads. `Grads` has exactly the layout of `Params` (usually
/// `struct Grads : Params {}`), so an optimizer or a finite-difference check
/// may walk both buffers in lock step.
///
/// Cache<B> holds what backward needs beyond x and y (LayerNorm's per-column
/// 1/sigma, the GRU's gates). Forward writes it; backward only reads it. One
/// cache per call site: BPTT over T steps keeps T caches. It may be empty.
///
/// Workspace<B> is backward's scratch (gradients of internal activations).
/// Its contents mean nothing between calls, so one workspace may serve every
/// call of the same layer type, e.g. all T steps of a BPTT sweep. It may be
/// empty.
///
/// forward(p, x, y, cache) writes y (every entry, whatever y held before)
/// and the cache. It never reads y.
///
/// backward(p, cache, ws, x, y, dy, dx, g) receives the x and y of the
/// matching forward call (unchanged since) and dy = dL/dy, and
///     dx += dL/dx          (ACCUMULATES)
///     g  += dL/dparams     (ACCUMULATES)
/// as llm.c and dlib's data gradients do: callers zero grads once per
/// optimizer step, and a tensor read by several consumers (skip branches,
/// BPTT, heads sharing a feature) simply sums their contributions. dx must
/// not alias x, y or dy.
/// Either output may be replaced by the tag `pig::nn::skip`: `dx = skip`
/// saves the input-gradient GEMM (first layer on constant inputs), `g =
/// skip` saves the weight-gradient GEMM (a frozen network that only passes
/// gradients through, gradients.md §2: "compute only activation gradients").
///
/// `g` is the layer's Grads, or any type derived from its Params (a composite
/// whose Grads derives from its Params, like the GRU, holds its LayerNorm's
/// gradients as LayerNorm::Params).
///
/// Layers whose Cache and Workspace are both empty (Dense, activations) also
/// offer the short forms `forward(p, x, y)` and `backward(p, x, dy, dx, g)`
/// (activations: `forward(x, y)`, `backward(x, y, dy, dx)`); LayerNorm, whose
/// backward does not need y or a workspace, offers `backward(p, c, x, dy, dx, g)`.
///
/// Cells with more than one input (the GRU: state h and input x) keep every
/// rule above but spell out their inputs, e.g. `forward(p, h, x, h_next, c)`
/// and `backward(p, c, ws, h, x, dh_next, dh, dx, g)`; they are not
/// single-input layers, so they do not go into a Sequential.
///
/// Allocation. forward and backward never allocate: all storage is in the
/// caller's tensor sets, and products go through pig::gemm (whose per-thread
/// packing scratch is allocated at the first product; call warm_up_gemm()).
///
/// init(p, rng, ...) fills parameters by a documented scheme (DreamerV3 2023,
/// algo.md §1): hidden kernels truncated-normal fan-avg, output kernels
/// uniform fan-avg times an outscale, biases 0, LayerNorm scale 1 / bias 0.
///
/// Composites (Sequential, Mlp) satisfy the same contract, so they nest.

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <tuple>
#include <type_traits>
#include <utility>

#include "pig/core/rng.hpp"
#include "pig/core/tensor.hpp"

namespace pig::nn {

/// Tag for an output of backward that the caller does not want computed.
struct Skip {};
inline constexpr Skip skip{};

template <class T>
inline constexpr bool is_skip_v = std::is_same_v<std::remove_cv_t<std::remove_reference_t<T>>, Skip>;

/// Compile-time rows / columns of an Eigen expression type as int (Eigen's
/// are enums of distinct types, which -Wextra refuses to compare directly).
template <class X>
inline constexpr int rows_v = static_cast<int>(X::RowsAtCompileTime);
template <class X>
inline constexpr int cols_v = static_cast<int>(X::ColsAtCompileTime);

/// A tensor set with no tensors: the Params of an activation, the Cache of a
/// Dense layer. Binding it allocates one (unused) aligned block.
template <class S>
struct EmptySet {
  using Scalar = S;
  template <class F>
  void each(F&&) {}
};

namespace detail {

/// Names "0", "1", ... for tensor sets indexed at compile time (Sequential).
inline constexpr const char* kIndexNames[] = {"0",  "1",  "2",  "3",  "4",  "5",  "6",  "7",  "8",  "9",  "10",
                                              "11", "12", "13", "14", "15", "16", "17", "18", "19", "20", "21",
                                              "22", "23", "24", "25", "26", "27", "28", "29", "30", "31"};
inline constexpr std::size_t kMaxIndexNames = sizeof(kIndexNames) / sizeof(kIndexNames[0]);

/// A tensor set made of a std::tuple of tensor sets or tensors, listed as
/// "0", "1", ... (the parameters of layer i of a Sequential are "i.*").
template <class S, class... Ts>
struct TupleSet {
  static_assert(sizeof...(Ts) <= kMaxIndexNames, "A TupleSet holds at most 32 members.");
  using Scalar = S;
  std::tuple<Ts...> items;
  template <class F>
  void each(F&& f) {
    each_impl(f, std::index_sequence_for<Ts...>{});
  }

 private:
  template <class F, std::size_t... I>
  void each_impl(F& f, std::index_sequence<I...>) {
    (f(kIndexNames[I], std::get<I>(items)), ...);
  }
};

/// TupleSet<S, Item<0>, ..., Item<N-1>>: the sets of a chain whose stages are
/// different types (the image encoder's and decoder's parameters, gradients
/// and workspaces, stage by stage).
template <class S, int N, template <int> class Item, class = std::make_integer_sequence<int, N>>
struct IndexedTupleSetOf;
template <class S, int N, template <int> class Item, int... I>
struct IndexedTupleSetOf<S, N, Item, std::integer_sequence<int, I...>> {
  using type = TupleSet<S, Item<I>...>;
};
template <class S, int N, template <int> class Item>
using IndexedTupleSet = typename IndexedTupleSetOf<S, N, Item>::type;

/// Truncated standard normal on [-2, 2] by rejection (about 95% accepted).
inline double truncated_normal2(Rng& rng) {
  for (;;) {
    const double z = rng.normal();
    if (std::abs(z) <= 2.0) return z;
  }
}

}  // namespace detail

/// Standard deviation of a standard normal truncated to [-2, 2]; dividing by
/// it makes the truncated draw have unit variance (DreamerV3 `Initializer`).
inline constexpr double kTruncNormal2Std = 0.87962566103423978;

/// Hidden-layer kernel init, DreamerV3 2023 `winit: normal, fan: avg`:
///
///     fan_avg = (fan_in + fan_out) / 2
///     std     = sqrt(scale / fan_avg) / 0.87962566
///     w_ij    = std * z,  z ~ N(0, 1) truncated to [-2, 2]
///
/// so Var(w) = scale / fan_avg. scale 0 gives exact zeros.
template <class S, int R, int C>
void init_normal_fan_avg(Tensor<S, R, C>& w, int fan_in, int fan_out, double scale, Rng& rng) {
  const double std = std::sqrt(scale / (0.5 * (fan_in + fan_out))) / kTruncNormal2Std;
  for (int i = 0; i < w.size; ++i) w.data[i] = scale == 0 ? S(0) : static_cast<S>(std * detail::truncated_normal2(rng));
}

/// Output-layer kernel init, DreamerV3 2023 `winit: uniform, fan: avg` with
/// the outscale entering as the variance scale (algo.md §1, §2):
///
///     limit = sqrt(3 * outscale / fan_avg),   w_ij ~ U(-limit, limit)
///
/// so Var(w) = outscale / fan_avg. For the outscales SafeDreamer uses (0 for
/// the reward head and critics, 1 elsewhere) this equals "sqrt(3 / fan_avg)
/// scaled by outscale"; outscale 0 gives exact zeros (heads predicting 0).
template <class S, int R, int C>
void init_uniform_fan_avg(Tensor<S, R, C>& w, int fan_in, int fan_out, double outscale, Rng& rng) {
  const double limit = std::sqrt(3.0 * outscale / (0.5 * (fan_in + fan_out)));
  for (int i = 0; i < w.size; ++i) w.data[i] = outscale == 0 ? S(0) : static_cast<S>(rng.uniform(-limit, limit));
}

}  // namespace pig::nn
