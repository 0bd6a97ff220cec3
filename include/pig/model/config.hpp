// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Model presets: a model's shape is a type.
///
/// Every size of the world model, actor and critics is a `static constexpr`
/// member of one preset struct, so a preset names one compiled model and the
/// checkpoint shape hash follows from it. Runtime knobs (learning rates,
/// seeds, loss scales, the task) live in plain structs elsewhere.
///
/// Presets (algo.md §8):
/// - Tiny: for tests; every path of the real models at sizes a gradient check
///   in double can afford.
/// - Small: the CPU default and the benchmark reference shape: 64x64x3 image,
///   CNN depth 16 (stages 16/32/64/128), deter 256, GRU input 256, 16x16
///   stochastic, heads 2x256, 255 bins, batch 16 x length 64.
/// - Paper: the PIGDreamer/SafeDreamer shape (algo.md §8: 48x48 stochastic,
///   deter 512, CNN depth 32, heads 2x512, batch 16 x 64).

namespace pig::model {

struct Tiny {
  using Scalar = float;
  static constexpr int image = 16;      ///< image side (pixels); 2 CNN stages down to 4x4
  static constexpr int channels = 3;
  static constexpr int cnn_depth = 4;
  static constexpr int deter = 16;      ///< GRU state h
  static constexpr int hidden = 16;     ///< RSSM MLP width (img_in, img_out, obs_out)
  static constexpr int stoch = 4;       ///< categorical groups S
  static constexpr int classes = 4;     ///< classes per group K
  static constexpr int units = 16;      ///< head / actor / critic width
  static constexpr int head_layers = 2;
  static constexpr int vec_units = 16;  ///< vector encoder/decoder width
  static constexpr int vec_layers = 2;
  static constexpr int bins = 255;      ///< two-hot bins (algo.md §2)
  static constexpr int batch = 2;       ///< B sequences per update
  static constexpr int seq = 5;         ///< T steps per sequence
  static constexpr int horizon = 4;     ///< H imagination steps
  static constexpr int imag_starts = 6; ///< imagination starts per update (<= B*T)
  static constexpr int action = 2;
};

struct Small {
  using Scalar = float;
  static constexpr int image = 64;
  static constexpr int channels = 3;
  static constexpr int cnn_depth = 16;
  static constexpr int deter = 256;
  static constexpr int hidden = 256;
  static constexpr int stoch = 16;
  static constexpr int classes = 16;
  static constexpr int units = 256;
  static constexpr int head_layers = 2;
  static constexpr int vec_units = 256;
  static constexpr int vec_layers = 2;
  static constexpr int bins = 255;
  static constexpr int batch = 16;
  static constexpr int seq = 64;
  static constexpr int horizon = 15;
  static constexpr int imag_starts = 256;  ///< random subset of the B*T = 1024 posteriors (algo.md §8)
  static constexpr int action = 2;
};

struct Paper {
  using Scalar = float;
  static constexpr int image = 64;
  static constexpr int channels = 3;
  static constexpr int cnn_depth = 32;
  static constexpr int deter = 512;
  static constexpr int hidden = 512;
  static constexpr int stoch = 48;
  static constexpr int classes = 48;
  static constexpr int units = 512;
  static constexpr int head_layers = 2;    ///< SD bsrp_lag (paper says 5; algo.md §7 A11)
  static constexpr int vec_units = 1024;
  static constexpr int vec_layers = 5;
  static constexpr int bins = 255;
  static constexpr int batch = 16;
  static constexpr int seq = 64;
  static constexpr int horizon = 15;
  static constexpr int imag_starts = 1024;  ///< all B*T posteriors, as SafeDreamer
  static constexpr int action = 2;
};

/// The same preset with another scalar (double for gradient checks).
template <class Cfg, class S>
struct WithScalar : Cfg {
  using Scalar = S;
};

/// Sizes derived from a preset.
template <class Cfg>
struct Dims {
  static constexpr int stoch_size = Cfg::stoch * Cfg::classes;  ///< flattened z
  static constexpr int feat = Cfg::deter + stoch_size;           ///< f = [h, z]
  static constexpr int steps = Cfg::batch * Cfg::seq;            ///< B*T columns of a training batch
  static_assert(Cfg::imag_starts <= Cfg::batch * Cfg::seq, "imag_starts cannot exceed B*T posterior states.");
};

}  // namespace pig::model
