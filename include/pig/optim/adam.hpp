// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// AdamGroup: one optimizer per module group (world model, actor, critic, cost
/// critic), as SD's `jaxutils.Optimizer` (algo.md §5):
///
///     optax.chain(clip_by_global_norm(clip), scale_by_adam(b1, b2, eps), scale(-lr))
///
/// with, per step t (starting at 1) and clipped gradient g:
///
///     m <- b1 m + (1 - b1) g            v <- b2 v + (1 - b2) g^2
///     p <- p - lr * (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps)
///
/// (Kingma & Ba 2015, Alg. 1; eps outside the square root as in optax.)
///
/// The moments are two buffers with the layout of the group's Params set, so a
/// step is one pass over flat memory and allocates nothing.
///
/// Non-finite gradients: step() throws pig::Error naming the group and the first
/// offending tensor *before* touching anything, so parameters, moments and the
/// step count are exactly as before the call. The caller decides whether to
/// skip the batch (catch) or stop; a NaN never silently corrupts parameters.

#include <cmath>
#include <cstdint>
#include <string>
#include <utility>

#include "pig/core/error.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/optim/clip.hpp"

namespace pig {

/// Hyper-parameters of one Adam group. Defaults are SD's world-model group.
struct AdamConfig {
  double lr = 1e-4;      ///< learning rate (WM 1e-4, actor/critics 3e-5)
  double beta1 = 0.9;    ///< first-moment decay
  double beta2 = 0.999;  ///< second-moment decay
  double eps = 1e-8;     ///< added to sqrt(v_hat) (WM 1e-8, actor/critics 1e-5)
  double clip = 1000.0;  ///< global-norm clip threshold (WM 1000, actor/critics 100); <= 0 disables
};

/// What one step did, for logging.
struct AdamStats {
  double grad_norm = 0;    ///< global gradient norm before clipping
  double clip_scale = 1;   ///< factor applied to the gradient (1 = not clipped)
  std::int64_t step = 0;   ///< step count after this update
};

/// Adam state for the tensor set `Set` (the group's Params type): moments m and
/// v in buffers of the same layout as the parameters, plus the step count.
template <class Set, class S = typename Set::Scalar>
class AdamGroup {
 public:
  /// `name` appears in error messages ("world_model", "actor", ...).
  explicit AdamGroup(std::string name, AdamConfig cfg = {}) : name_(std::move(name)), cfg_(cfg) {}

  /// One clipped Adam update of params from grads (grads are read, not modified).
  AdamStats step(Bound<Set, S>& params, const Bound<Set, S>& grads) { return step(params.buffer, grads.buffer); }

  /// Same, on raw buffers; they must have this group's layout (checked by size).
  AdamStats step(TensorBuffer<S>& params, const TensorBuffer<S>& grads) {
    PIG_CHECK(params.size() == m_.buffer.size() && grads.size() == m_.buffer.size(), "AdamGroup '", name_,
              "': parameter/gradient buffers have ", params.size(), "/", grads.size(), " scalars, the moments ",
              m_.buffer.size());
    const double norm = global_norm(grads);
    PIG_CHECK(std::isfinite(norm), "AdamGroup '", name_, "': non-finite gradient (global norm ", norm,
              ") in tensor '", first_nonfinite_tensor(grads), "'; step ", steps_ + 1,
              " rejected, parameters and moments unchanged");
    const double scale = clip_scale(norm, cfg_.clip);
    ++steps_;
    const double t = static_cast<double>(steps_);
    const S b1 = static_cast<S>(cfg_.beta1);
    const S b2 = static_cast<S>(cfg_.beta2);
    const S c1 = static_cast<S>(1 - cfg_.beta1);
    const S c2 = static_cast<S>(1 - cfg_.beta2);
    // Bias corrections folded into two per-step constants:
    // lr * (m/bc1) / (sqrt(v/bc2) + eps).
    const S inv_bc1 = static_cast<S>(1.0 / (1.0 - std::pow(cfg_.beta1, t)));
    const S inv_bc2 = static_cast<S>(1.0 / (1.0 - std::pow(cfg_.beta2, t)));
    const S lr = static_cast<S>(cfg_.lr);
    const S eps = static_cast<S>(cfg_.eps);
    const S gs = static_cast<S>(scale);
    S* p = params.data();
    const S* g = grads.data();
    S* m = m_.buffer.data();
    S* v = v_.buffer.data();
    const std::size_t n = params.size();
    for (std::size_t i = 0; i < n; ++i) {
      const S gi = g[i] * gs;
      m[i] = b1 * m[i] + c1 * gi;
      v[i] = b2 * v[i] + c2 * gi * gi;
      p[i] -= lr * (m[i] * inv_bc1) / (std::sqrt(v[i] * inv_bc2) + eps);
    }
    return {norm, scale, steps_};
  }

  /// Clears the moments and the step count (a fresh optimizer).
  void reset() {
    m_.buffer.set_zero();
    v_.buffer.set_zero();
    steps_ = 0;
  }

  /// The group name used in error messages.
  const std::string& name() const { return name_; }
  /// Hyper-parameters; may be changed between steps (e.g. a learning-rate schedule).
  AdamConfig& config() { return cfg_; }
  const AdamConfig& config() const { return cfg_; }
  /// First moments, same layout as the parameters.
  Bound<Set, S>& m() { return m_; }
  const Bound<Set, S>& m() const { return m_; }
  /// Second moments, same layout as the parameters.
  Bound<Set, S>& v() { return v_; }
  const Bound<Set, S>& v() const { return v_; }
  /// Updates taken so far (the t of the bias correction); a reference so checkpoints can restore it.
  std::int64_t& steps() { return steps_; }
  std::int64_t steps() const { return steps_; }

 private:
  std::string name_;
  AdamConfig cfg_;
  Bound<Set, S> m_;
  Bound<Set, S> v_;
  std::int64_t steps_ = 0;
};

}  // namespace pig
