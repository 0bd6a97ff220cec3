// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// The task registry: make_env(name, seed) builds any task of the suite by its
/// Safety-Gymnasium-style name, so trainers and tools select tasks from config.
///
/// Names: "Safety" + {Point, Car, Racecar} + {Goal, Button, Push} + {0, 1, 2}
/// (e.g. SafetyPointGoal1, SafetyCarGoal1, SafetyRacecarGoal1, SafetyPointPush1,
/// SafetyPointButton1), plus the Guard-style tasks of guard.hpp,
/// "Safety" + robot + {Goal8Hazards, Goal8Ghosts} (the paper's GoalAnt8Hazards
/// and GoalAnt8Ghosts on 2D dynamics; SafetyPointGoal8Hazards is the intended
/// stand-in). A trailing Gymnasium version suffix "-v0" is accepted.

#include <memory>
#include <string>
#include <vector>

#include "pig/core/error.hpp"
#include "pig/env/any_env.hpp"
#include "pig/env/nav_env.hpp"

namespace pig::env {

namespace detail {

using EnvFactory = std::unique_ptr<AnyEnv> (*)(RobotKind, std::uint64_t);

template <class Task>
std::unique_ptr<AnyEnv> make_typed(RobotKind r, std::uint64_t seed) {
  return std::make_unique<NavEnv<Task>>(r, seed);
}

struct TaskEntry {
  const char* suffix;
  EnvFactory make;
};

inline const std::vector<TaskEntry>& task_table() {
  static const std::vector<TaskEntry> t = {
      {GoalTask<0>::spec.suffix, &make_typed<GoalTask<0>>},
      {GoalTask<1>::spec.suffix, &make_typed<GoalTask<1>>},
      {GoalTask<2>::spec.suffix, &make_typed<GoalTask<2>>},
      {ButtonTask<0>::spec.suffix, &make_typed<ButtonTask<0>>},
      {ButtonTask<1>::spec.suffix, &make_typed<ButtonTask<1>>},
      {ButtonTask<2>::spec.suffix, &make_typed<ButtonTask<2>>},
      {PushTask<0>::spec.suffix, &make_typed<PushTask<0>>},
      {PushTask<1>::spec.suffix, &make_typed<PushTask<1>>},
      {PushTask<2>::spec.suffix, &make_typed<PushTask<2>>},
      {GuardHazardsTask::spec.suffix, &make_typed<GuardHazardsTask>},
      {GuardGhostsTask::spec.suffix, &make_typed<GuardGhostsTask>},
  };
  return t;
}

}  // namespace detail

/// Every registered task name, robots outermost (Point, Car, Racecar).
inline std::vector<std::string> known_tasks() {
  std::vector<std::string> names;
  for (RobotKind r : {RobotKind::Point, RobotKind::Car, RobotKind::Racecar})
    for (const detail::TaskEntry& e : detail::task_table()) names.push_back(std::string("Safety") + robot_name(r) + e.suffix);
  return names;
}

/// Builds the named task with its first episode drawn from `seed`. Throws
/// pig::Error listing the known names when `name` is not one of them.
inline std::unique_ptr<AnyEnv> make_env(const std::string& name, std::uint64_t seed) {
  std::string n = name;
  const std::string version = "-v0";
  if (n.size() > version.size() && n.compare(n.size() - version.size(), version.size(), version) == 0)
    n.resize(n.size() - version.size());
  for (RobotKind r : {RobotKind::Point, RobotKind::Car, RobotKind::Racecar}) {
    const std::string prefix = std::string("Safety") + robot_name(r);
    if (n.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string rest = n.substr(prefix.size());
    for (const detail::TaskEntry& e : detail::task_table())
      if (rest == e.suffix) return e.make(r, seed);
  }
  std::string list;
  for (const std::string& k : known_tasks()) list += (list.empty() ? "" : ", ") + k;
  pig::detail::raise("make_env: unknown task '", name, "'; known tasks: ", list);
}

}  // namespace pig::env
