// SPDX-License-Identifier: MIT
#pragma once
// Analytic GEMM FLOP counts of a preset's model updates (bench_model.cpp,
// bench_methods.cpp): Flops<Preset>. A matmul of (M x K)(K x N) is 2·M·N·K; a convolution
// (transposed or not) is its im2col GEMM, 2·out_pixels·cout·k²·cin (the direct
// form's work; a layer in Winograd form, conv2d.hpp, does 9/16 of it). A layer's
// backward is one GEMM for the weight gradient and one for the input gradient,
// each the size of the forward, minus whichever of the two is skipped.
// Elementwise work is not counted: FLOPS is a lower bound on the useful rate.

#include "pig/model/config.hpp"

namespace pig::bench::flops {

constexpr int kLidar = 60;  ///< SafetyPointGoal1 sensor vector
constexpr int kPriv = 33;   ///< SafetyPointGoal1 privileged vector

/// An MLP head In -> units x head_layers -> Out (Dense layers only).
struct MlpMacs {
  double first = 0;  // the first layer (its input gradient is optional)
  double total = 0;
};
constexpr MlpMacs mlp_macs(double in, double units, int layers, double out) {
  MlpMacs m;
  m.first = in * units;
  m.total = m.first + (layers - 1) * units * units + (out > 0 ? units * out : 0.0);
  return m;
}

/// The counts of one preset Cfg (model/config.hpp).
template <class Cfg>
struct Flops {
  static constexpr double kF = Cfg::deter + Cfg::stoch * Cfg::classes;  // feature [h; z]
  static constexpr double kSK = Cfg::stoch * Cfg::classes;

  static constexpr int stages() {
    int n = 0;
    for (int s = Cfg::image; s > 4; s /= 2) ++n;
    return n;
  }

  /// CNN encoder: stage i is a k4 s2 conv to (image >> (i+1))² x (depth << i).
  static constexpr MlpMacs encoder_macs() {
    MlpMacs m;
    for (int i = 0; i < stages(); ++i) {
      const double out = Cfg::image >> (i + 1);
      const double cin = i == 0 ? Cfg::channels : (Cfg::cnn_depth << (i - 1));
      const double cout = Cfg::cnn_depth << i;
      const double macs = out * out * cout * 16.0 * cin;
      if (i == 0) m.first = macs;
      m.total += macs;
    }
    return m;
  }
  static constexpr double embed_size() { return 16.0 * (Cfg::cnn_depth << (stages() - 1)); }

  /// CNN decoder: Linear(F -> 4²·top) then k4 s2 transposed convs up to image² x channels.
  static constexpr double decoder_macs() {
    const int n = stages();
    double m = kF * embed_size();
    for (int i = 0; i < n; ++i) {
      const double out = 4 << (i + 1);
      const double cin = Cfg::cnn_depth << (n - 1 - i);
      const double cout = i + 1 == n ? Cfg::channels : (Cfg::cnn_depth << (n - 2 - i));
      m += out * out * cout * 16.0 * cin / 4.0;  // each input pixel meets k²/stride² = 4 taps per output pixel
    }
    return m;
  }

  /// RSSM img_step (img_in, GRU over [h; x], img_out, img_stats).
  static constexpr double img_step_macs() {
    return (kSK + Cfg::action) * Cfg::hidden + 3.0 * Cfg::deter * (Cfg::deter + Cfg::hidden) +
           double(Cfg::deter) * Cfg::hidden + double(Cfg::hidden) * kSK;
  }
  /// RSSM posterior (obs_out over [h; e], obs_stats).
  static constexpr double posterior_macs(double embed) {
    return (Cfg::deter + embed) * Cfg::hidden + Cfg::hidden * kSK;
  }

  static constexpr MlpMacs bins_head() { return mlp_macs(kF, Cfg::units, Cfg::head_layers, Cfg::bins); }
  static constexpr MlpMacs cont_head() { return mlp_macs(kF, Cfg::units, Cfg::head_layers, 1); }
  static constexpr MlpMacs actor_head() { return mlp_macs(kF, Cfg::units, Cfg::head_layers, 2 * Cfg::action); }

  /// World-model update per column: forward F, backward 2F (weight + input
  /// gradients everywhere except the encoder's first input gradient).
  static constexpr double wm_flops(double enc_first, double enc_total, double embed, double dec_total) {
    const double fwd = enc_total + img_step_macs() + posterior_macs(embed) + 2 * bins_head().total +
                       cont_head().total + dec_total;
    const double bwd = 2 * fwd - enc_first;
    return 2.0 * (fwd + bwd) * Cfg::batch * Cfg::seq;
  }
  static constexpr double pixel_wm_flops() {
    return wm_flops(encoder_macs().first, encoder_macs().total, embed_size(), decoder_macs());
  }
  static constexpr MlpMacs lidar_enc() { return mlp_macs(kLidar, Cfg::vec_units, Cfg::vec_layers, 0); }
  static constexpr double lidar_dec() { return mlp_macs(kF, Cfg::vec_units, Cfg::vec_layers, kLidar).total; }
  static constexpr double lidar_wm_flops() {
    return wm_flops(lidar_enc().first, lidar_enc().total, Cfg::vec_units, lidar_dec());
  }

  /// SafeDreamer's actor-critic update: critics and heads on f, one RSSM.
  static constexpr double ac_flops() { return imagination_ac_flops(kF, 1); }
  /// Policy step, one column: encoder, img_step, posterior, actor.
  static constexpr double policy_flops(double enc_total, double embed) {
    return 2.0 * (enc_total + img_step_macs() + posterior_macs(embed) + actor_head().total);
  }


  /// The privileged world models (model/privileged_world_model.hpp) on pixels:
  /// SafeDreamer's update plus, when `privileged`, Enc^+ (MLP on i), RSSM^+
  /// (img_step and posterior on e^+) and Dec^+ (f^+ -> i), with the heads on
  /// f^± (2F inputs); `oracle`: the oracle posterior over [h; e^-; e^+];
  /// `decode_priv`: Dec^-_vec (F -> i); `full`: Scaffolder's full model, a second
  /// CNN encoder and decoder of o on RSSM^+ (e^+ = [Enc^+(i); Enc^+_img(o)]), the
  /// heads on f^+ alone, and the embed head f^+ -> e^- (its input is sg).
  static constexpr double privileged_wm_flops(bool privileged, bool oracle, bool decode_priv, bool full = false) {
    const double hf = privileged && !full ? 2 * kF : kF;
    const MlpMacs bins = mlp_macs(hf, Cfg::units, Cfg::head_layers, Cfg::bins);
    const MlpMacs cont = mlp_macs(hf, Cfg::units, Cfg::head_layers, 1);
    const MlpMacs penc = mlp_macs(kPriv, Cfg::vec_units, Cfg::vec_layers, 0);
    const double pdec = mlp_macs(kF, Cfg::vec_units, Cfg::vec_layers, kPriv).total;
    const MlpMacs embed_head = mlp_macs(kF, Cfg::units, Cfg::head_layers, embed_size());
    double fwd = encoder_macs().total + img_step_macs() + posterior_macs(embed_size()) + 2 * bins.total + cont.total +
                 decoder_macs();
    double skipped = encoder_macs().first;
    if (privileged) {
      fwd += penc.total + img_step_macs() + posterior_macs(Cfg::vec_units + (full ? embed_size() : 0)) + pdec;
      skipped += penc.first;
    }
    if (full) {
      fwd += encoder_macs().total + decoder_macs() + embed_head.total;
      skipped += encoder_macs().first + embed_head.first;
    }
    if (oracle) fwd += posterior_macs(embed_size() + Cfg::vec_units);
    if (decode_priv) fwd += pdec;
    return 2.0 * (fwd + 2 * fwd - skipped) * Cfg::batch * Cfg::seq;
  }

  /// Actor-critic update with critics on `hf` inputs, the reward/cost/continue
  /// heads on `head_hf` (0: hf) inputs, `rssms` RSSM prior steps and `extra`
  /// further MACs per imagined column and step (Nested Latent Imagination's
  /// embed head and naive posterior).
  /// Columns: N starts, H steps, NC = (H+1)·N trajectory columns.
  ///   forward:  actor on NC; the prior steps on H·N; reward, cost, cont, 2 critics
  ///             and 2 slow critics on NC.
  ///   backward: reward, cost, critic, cost-critic activation gradients (1x) on NC;
  ///             the prior steps' activation gradients (1x) on H·N; actor weight
  ///             gradients + hidden input gradients (2x − first) on H·N; both
  ///             critics' weight gradients + hidden input gradients (2x − first) on NC.
  static constexpr double imagination_ac_flops(double hf, int rssms, double head_hf = 0, double extra = 0) {
    constexpr double n = Cfg::imag_starts, h = Cfg::horizon, nc = (Cfg::horizon + 1) * n, hn = h * n;
    const MlpMacs crit = mlp_macs(hf, Cfg::units, Cfg::head_layers, Cfg::bins);
    const MlpMacs bins = mlp_macs(head_hf > 0 ? head_hf : hf, Cfg::units, Cfg::head_layers, Cfg::bins);
    const MlpMacs cont = mlp_macs(head_hf > 0 ? head_hf : hf, Cfg::units, Cfg::head_layers, 1);
    const double step = rssms * img_step_macs() + extra;
    const double fwd = actor_head().total * nc + step * hn + (2 * bins.total + 4 * crit.total + cont.total) * nc;
    const double bwd = (2 * bins.total + 2 * crit.total) * nc + step * hn +
                       (2 * actor_head().total - actor_head().first) * hn + 2 * (2 * crit.total - crit.first) * nc;
    return 2.0 * (fwd + bwd);
  }

  /// Nested Latent Imagination's extra work per imagined step: the embed head on
  /// f^+ and the naive posterior on its prediction.
  static constexpr double nli_step_macs() {
    return mlp_macs(kF, Cfg::units, Cfg::head_layers, embed_size()).total + posterior_macs(embed_size());
  }
};

}  // namespace pig::bench::flops
