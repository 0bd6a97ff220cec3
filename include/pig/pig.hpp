// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Umbrella header: everything in pig::pig (Eigen only). The environment suite,
/// which needs Box2D and libpng, is pig/env/env.hpp (target pig::env).

#include "pig/core/config.hpp"
#include "pig/core/error.hpp"
#include "pig/kernels/gemm.hpp"
#include "pig/core/math.hpp"
#include "pig/core/rng.hpp"
#include "pig/kernels/sgemm.hpp"
#include "pig/kernels/simd.hpp"
#include "pig/core/tensor.hpp"
#include "pig/core/tensor_set.hpp"

#include "pig/nn/activations.hpp"
#include "pig/kernels/bf16_dot.hpp"
#include "pig/nn/bf16_encoder.hpp"
#include "pig/nn/bf16_layers.hpp"
#include "pig/kernels/bf16_matrix.hpp"
#include "pig/nn/conv2d.hpp"
#include "pig/nn/conv_transpose2d.hpp"
#include "pig/nn/dense.hpp"
#include "pig/nn/gru.hpp"
#include "pig/nn/image_decoder.hpp"
#include "pig/nn/image_encoder.hpp"
#include "pig/nn/layer.hpp"
#include "pig/nn/layer_norm.hpp"
#include "pig/nn/mlp.hpp"
#include "pig/nn/sequential.hpp"

#include "pig/dist/bernoulli.hpp"
#include "pig/dist/mse.hpp"
#include "pig/dist/normal_head.hpp"
#include "pig/dist/onehot_categorical.hpp"
#include "pig/dist/two_hot.hpp"

#include "pig/optim/adam.hpp"
#include "pig/optim/clip.hpp"
#include "pig/optim/ema.hpp"

#include "pig/io/checkpoint.hpp"

#include "pig/model/codec_set.hpp"
#include "pig/model/config.hpp"
#include "pig/model/heads.hpp"
#include "pig/model/image_codec.hpp"
#include "pig/model/imagine.hpp"
#include "pig/model/privileged_world_model.hpp"
#include "pig/model/rssm.hpp"
#include "pig/model/rssm_sequence.hpp"
#include "pig/model/vector_codec.hpp"
#include "pig/model/world_model.hpp"

#include "pig/agent/actor_critic.hpp"
#include "pig/agent/distill.hpp"
#include "pig/agent/lagrangian.hpp"
#include "pig/agent/lambda_return.hpp"
#include "pig/agent/pig_dreamer.hpp"
#include "pig/agent/policy.hpp"
#include "pig/agent/return_norm.hpp"
#include "pig/agent/safe_dreamer.hpp"
#include "pig/agent/scaffolder.hpp"
#include "pig/deploy/controller.hpp"

#include "pig/train/metrics.hpp"
#include "pig/train/ratio.hpp"
#include "pig/train/replay.hpp"
