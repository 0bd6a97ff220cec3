// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// ActionRepeat: the agent-step wrapper PIGDreamer trains with (env.md §0):
/// each agent action is applied for `repeat` env steps (default 4), reward and
/// cost are summed, and the loop stops early when the episode ends. An episode
/// is then 250 agent steps.
///
/// The wrapped privileged vector reports the past three *agent* actions in its
/// past{1,2,3}_action entries (the inner env would show the same action
/// repeated), so the privileged layout and names stay those of the inner task.

#include <algorithm>
#include <array>
#include <memory>

#include "pig/core/error.hpp"
#include "pig/env/any_env.hpp"
#include "pig/env/task.hpp"

namespace pig::env {

/// Agent steps per env step in PIGDreamer (paper Table "Hyperparameters").
constexpr int kDefaultActionRepeat = 4;

class ActionRepeat final : public AnyEnv {
 public:
  /// Wraps `env` (owned). repeat >= 1.
  explicit ActionRepeat(std::unique_ptr<AnyEnv> env, int repeat = kDefaultActionRepeat)
      : env_(std::move(env)), repeat_(repeat) {
    PIG_CHECK(env_ != nullptr, "ActionRepeat: null env");
    PIG_CHECK(repeat_ >= 1, "ActionRepeat: repeat must be >= 1, got ", repeat_);
    PIG_CHECK(env_->info().action_size <= 2, "ActionRepeat: action_size > 2 is not supported");
    info_ = env_->info();
    info_.dt = env_->info().dt * static_cast<float>(repeat_);
    info_.max_steps = (env_->info().max_steps + repeat_ - 1) / repeat_;
  }

  /// Simulated seconds and step limit are per agent step; names are the inner ones.
  const TaskInfo& info() const override { return info_; }
  void reset(std::uint64_t seed) override {
    env_->reset(seed);
    start();
  }
  void reset() override {
    env_->reset();
    start();
  }

  /// Applies `action` up to repeat times; reward, cost and goal_achieved are
  /// accumulated (sum, sum, any); terminated/truncated come from the last env step.
  StepResult step(const float* action) override {
    StepResult total;
    for (int k = 0; k < repeat_; ++k) {
      const StepResult r = env_->step(action);
      total.reward += r.reward;
      total.cost += r.cost;
      total.goal_achieved = total.goal_achieved || r.goal_achieved;
      total.terminated = r.terminated;
      total.truncated = r.truncated;
      if (r.terminated || r.truncated) break;
    }
    const int a = info_.action_size;
    for (int i = 0; i < a; ++i) {
      past_[static_cast<std::size_t>(4 + i)] = past_[static_cast<std::size_t>(2 + i)];
      past_[static_cast<std::size_t>(2 + i)] = past_[static_cast<std::size_t>(i)];
      past_[static_cast<std::size_t>(i)] = std::clamp(action[i], -1.0f, 1.0f);
    }
    ++steps_;
    return total;
  }

  const Scene& scene() const override { return env_->scene(); }
  void privileged(float* out) const override {
    env_->privileged(out);
    std::copy(past_.begin(), past_.end(), out + kPastActionOffset);
  }
  void sensors(float* out) const override { env_->sensors(out); }
  /// Agent steps since reset.
  int steps() const override { return steps_; }

  AnyEnv& inner() { return *env_; }
  const AnyEnv& inner() const { return *env_; }
  int repeat() const { return repeat_; }

 private:
  void start() {
    past_.fill(0.0f);
    steps_ = 0;
  }

  std::unique_ptr<AnyEnv> env_;
  int repeat_;
  TaskInfo info_;
  std::array<float, 6> past_{};
  int steps_ = 0;
};

}  // namespace pig::env
