// expect: Sequential: the out_size of layer I must equal the in_size of layer I
// SPDX-License-Identifier: MIT
// Chaining a Dense with 8 outputs into a Tanh of size 6 must not compile, and
// the diagnostic must be Sequential's sentence, not Eigen's internals.

#include "pig/nn/activations.hpp"
#include "pig/nn/dense.hpp"
#include "pig/nn/sequential.hpp"

using Bad = pig::nn::Sequential<pig::nn::Dense<float, 4, 8>, pig::nn::Tanh<float, 6>>;

int main() { return Bad::out_size; }
