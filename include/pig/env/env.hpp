// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Umbrella header for pig::env, the Box2D re-creation of the Safety-Gymnasium
/// navigation suite (env.md): tasks, robots, sensors, privileged vectors,
/// registry, the action-repeat wrapper, the views that render a Scene
/// (first-person camera, top-down view, PNG output, VisionEnv) and the
/// scripted smoke-test policy.

#include "pig/env/action_repeat.hpp"
#include "pig/env/any_env.hpp"
#include "pig/env/button.hpp"
#include "pig/env/camera.hpp"
#include "pig/env/geometry.hpp"
#include "pig/env/goal.hpp"
#include "pig/env/guard.hpp"
#include "pig/env/layout.hpp"
#include "pig/env/nav_env.hpp"
#include "pig/env/objects.hpp"
#include "pig/env/png.hpp"
#include "pig/env/privileged.hpp"
#include "pig/env/push.hpp"
#include "pig/env/registry.hpp"
#include "pig/env/robot.hpp"
#include "pig/env/scene.hpp"
#include "pig/env/scripted.hpp"
#include "pig/env/sensors.hpp"
#include "pig/env/task.hpp"
#include "pig/env/topdown.hpp"
#include "pig/env/vision.hpp"
