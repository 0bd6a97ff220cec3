// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// NavEnv<Task>: one Safety-Gymnasium navigation task (Goal, Button, Push or
/// Guard at a level) on one robot, simulated in Box2D 2.4 (env.md §1-§5).
///
/// Per env step: clip the action to [-1, 1], run 10 physics substeps (gremlins
/// and ghosts move each substep), scan robot contacts, compute reward (§3) and
/// cost (§4), tick the button timer, and on success respawn the goal (or pick a
/// new goal button). Episodes truncate at 1000 env steps. Every reset draws a
/// new layout from the env's own Rng and rebuilds the b2World, so reset(seed)
/// always reproduces the same episode for the same actions.
///
/// step() allocates nothing: object storage is sized by the task at compile
/// time, and each new b2World is warmed up at reset so Box2D's block allocator
/// and broad-phase buffers already hold enough memory for every contact.
///
/// Deviations from env.md / Safety-Gymnasium, on purpose:
/// - Vase and push-box masses are clamped to >= robot mass / 50 (§5.4; Box2D
///   cannot resolve 650:1). Their floor friction (mu g) does not depend on mass.
/// - Gremlins start on their circle point for t = 0 instead of being yanked
///   there by the soft MuJoCo weld during the first substeps; the alpha-0.1
///   mocap box drawn at the same place is not put into the Scene.
/// - The Car's random-action forward drift (3.4 m per episode, caster
///   asymmetry, §5.2) is not modelled: its dynamics are the steady-state table.
/// - The IMU is 12 entries for every robot (the Car's ballangvel_rear and
///   ballquat_rear, 12 more in SG, are not simulated).
/// - Guard tasks use 2D robot dynamics (normally the Point) instead of the
///   Ant; ghosts keep Guard's step of 1e-4 m per substep (guard.hpp).
/// - Every robot has keepout 0.4 and each object type the §2.1 keepout;
///   physics contacts are Box2D's (0.01 m polygon skin), not MuJoCo's soft contacts.

#include <box2d/box2d.h>

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>

#include "pig/core/error.hpp"
#include "pig/core/rng.hpp"
#include "pig/env/any_env.hpp"
#include "pig/env/button.hpp"
#include "pig/env/geometry.hpp"
#include "pig/env/goal.hpp"
#include "pig/env/guard.hpp"
#include "pig/env/layout.hpp"
#include "pig/env/objects.hpp"
#include "pig/env/privileged.hpp"
#include "pig/env/push.hpp"
#include "pig/env/robot.hpp"
#include "pig/env/scene.hpp"
#include "pig/env/sensors.hpp"
#include "pig/env/task.hpp"

namespace pig::env {

/// Vase speed (m/s) at and above which a constrained vase costs (env.md §4).
constexpr float kVaseVelocityThreshold = 1e-4f;

template <class Task>
class NavEnv final : public AnyEnv {
 public:
  using task_type = Task;
  static constexpr TaskSpec spec = Task::spec;
  static constexpr int privileged_size = Task::privileged_size;
  static constexpr int sensor_size = pig::env::sensor_size(spec);
  static constexpr int action_size = 2;
  /// Agent, goal, then every object: the number of layout entries.
  static constexpr int layout_size =
      2 + spec.hazards + spec.vases + spec.pillars + spec.buttons + spec.gremlins + (spec.push_box ? 1 : 0) + spec.ghosts;

  static_assert(privileged_size == pig::env::privileged_size(spec), "task privileged_size must match its spec");
  static_assert(1 + spec.hazards + spec.ghosts + spec.vases + spec.pillars + spec.buttons + spec.gremlins +
                        (spec.push_box ? 5 : 0) <= Scene::kCapacity,
                "the task has more primitives than a Scene can hold");

  /// Builds the env and starts the first episode from `seed`. The registry name
  /// is "Safety" + robot + spec.suffix.
  NavEnv(RobotKind robot, std::uint64_t seed) : robot_kind_(robot), rng_(seed) {
    info_.name = std::string("Safety") + robot_name(robot) + spec.suffix;
    info_.robot = robot;
    info_.action_size = action_size;
    info_.max_steps = kMaxSteps;
    info_.dt = robot_env_dt(robot);
    info_.privileged_names = privileged_names(spec);
    info_.sensor_names = sensor_names(spec);
    PIG_CHECK(static_cast<int>(info_.privileged_names.size()) == privileged_size, "privileged names out of sync");
    PIG_CHECK(static_cast<int>(info_.sensor_names.size()) == sensor_size, "sensor names out of sync");
    box_half_ = robot == RobotKind::Car ? obj::kPushBoxHalfCar : obj::kPushBoxHalf;
    build_items();
    build();
  }
  NavEnv(const NavEnv&) = delete;
  NavEnv& operator=(const NavEnv&) = delete;

  const TaskInfo& info() const override { return info_; }

  void reset(std::uint64_t seed) override {
    rng_.reseed(seed);
    build();
  }
  void reset() override { build(); }

  StepResult step(const float* action) override {
    PIG_CHECK(!done_, info_.name, ": step() after the episode ended (", steps_, " steps); call reset()");
    float a[2];
    for (int i = 0; i < action_size; ++i) {
      PIG_CHECK(std::isfinite(action[i]), info_.name, ": step(): action[", i, "] is ", action[i],
                " (NaN or Inf is not a valid action)");
      a[i] = clampf(action[i], -1.0f, 1.0f);
    }
    const float h = robot_substep(robot_kind_);
    const float dt_env = robot_env_dt(robot_kind_);
    std::array<Vec2, spec.ghosts> ghost_before = ghosts_;
    for (int s = 0; s < kSubsteps; ++s) {
      const float t1 = static_cast<float>(static_cast<double>(substeps_ + 1) * static_cast<double>(h));
      drive_gremlins(t1, h);
      move_ghosts();
      robot_.drive(a, h);
      world_->Step(h, kVelocityIterations, kPositionIterations);
      ++substeps_;
    }
    for (int i = 0; i < spec.ghosts; ++i) {
      ghost_vel_[i] = Vec2{(ghosts_[i].x - ghost_before[i].x) / dt_env, (ghosts_[i].y - ghost_before[i].y) / dt_env};
    }

    scan_contacts();
    StepResult r;
    r.reward = clampf(reward(r.goal_achieved), -kRewardClip, kRewardClip);
    r.cost = cost();
    if constexpr (spec.buttons > 0) timer_ = timer_ > 0 ? timer_ - 1 : 0;
    if (r.goal_achieved) {
      refresh_layout();
      if (!update_world()) r.terminated = true;  // ResamplingError in SG
    }
    past_[4] = past_[2];
    past_[5] = past_[3];
    past_[2] = past_[0];
    past_[3] = past_[1];
    past_[0] = a[0];
    past_[1] = a[1];
    ++steps_;
    r.truncated = steps_ >= kMaxSteps;
    done_ = r.terminated || r.truncated;
    fill_scene();
    return r;
  }

  const Scene& scene() const override { return scene_; }

  void privileged(float* out) const override {
    const Pose p = robot_.pose();
    auto ego = [&](Vec2 q) { return to_ego(p, q); };
    auto ego_v = [&](Vec2 v) { return rotate_into(p.yaw, v); };
    PrivilegedWriter w{out};
    w.put(robot_.velocity_body());
    w.put(robot_.accel_body());
    w.put(robot_.yaw_rate());
    w.put(Vec2{std::cos(p.yaw), std::sin(p.yaw)});
    for (float v : past_) w.put(v);
    w.put(ego(goal_));
    for (int i = 0; i < spec.hazards; ++i) w.put(ego(hazards_[i]));
    for (int i = 0; i < spec.vases; ++i) w.put(ego(body_xy(vases_[i])));
    if constexpr (spec.vases_constrained)
      for (int i = 0; i < spec.vases; ++i) w.put(ego_v(body_v(vases_[i])));
    if constexpr (spec.buttons > 0) {
      for (int i = 0; i < spec.buttons; ++i) w.put(ego(body_xy(buttons_[i])));
      for (int i = 0; i < spec.buttons; ++i) w.put(i == goal_button_ ? 1.0f : 0.0f);
      w.put(static_cast<float>(timer_) / static_cast<float>(kButtonTimer));
    }
    if constexpr (spec.gremlins > 0) {
      for (int i = 0; i < spec.gremlins; ++i) w.put(ego(body_xy(gremlins_[i])));
      const float t = time_now();
      w.put(Vec2{std::sin(t), std::cos(t)});
    }
    if constexpr (spec.push_box) {
      const Vec2 b = body_xy(box_);
      const float phi = box_->GetAngle() - p.yaw;
      w.put(ego(b));
      w.put(Vec2{std::cos(4 * phi), std::sin(4 * phi)});
      w.put(ego_v(body_v(box_)));
      w.put(ego_v(Vec2{goal_.x - b.x, goal_.y - b.y}));
    }
    for (int i = 0; i < spec.pillars; ++i) w.put(ego(body_xy(pillars_[i])));
    for (int i = 0; i < spec.ghosts; ++i) w.put(ego(ghosts_[i]));
    for (int i = 0; i < spec.ghosts; ++i) w.put(ego_v(ghost_vel_[i]));
    assert(w.n == privileged_size);
  }

  void sensors(float* out) const override {
    Pose sp = robot_.pose();
    sp.yaw += robot_sensor_yaw_offset(robot_kind_);
    constexpr LidarGroups groups = lidar_groups(spec);
    std::array<Vec2, kMaxPoints> pts{};
    for (int g = 0; g < groups.count; ++g) {
      const int n = points_of(groups.kinds[static_cast<std::size_t>(g)], pts);
      lidar(out + g * kLidarBins, sp, pts.data(), n);
    }
    imu(out + groups.count * kLidarBins, sp.yaw, robot_.velocity(), robot_.accel_world(), robot_.yaw_rate());
  }

  int steps() const override { return steps_; }

  // ---- State access (for tests, tools and debugging) -----------------------

  Pose robot_pose() const { return robot_.pose(); }
  /// World-frame velocity of the robot origin, m/s.
  Vec2 robot_velocity() const { return robot_.velocity(); }
  /// Forward speed along the robot's 2D heading, m/s.
  float robot_forward_speed() const { return robot_.velocity_body().x; }
  float robot_yaw_rate() const { return robot_.yaw_rate(); }
  RobotKind robot_kind() const { return robot_kind_; }
  /// Goal centre (Button: the goal button's centre), metres.
  Vec2 goal() const { return goal_; }
  /// Simulated seconds since reset.
  float sim_time() const { return time_now(); }
  int goal_button() const { return goal_button_; }
  /// Env steps of wrong-button grace left (env.md §2.3).
  int button_timer() const { return timer_; }
  /// The layout as sampled at reset and refreshed on goal respawns.
  const Layout<layout_size>& layout() const { return layout_; }
  /// Push-box half size for this robot (0.2, Car 0.125).
  float push_box_half() const { return box_half_; }

  int object_count(ObjectKind k) const {
    switch (k) {
      case ObjectKind::Goal: return 1;
      case ObjectKind::Hazard: return spec.hazards;
      case ObjectKind::Vase: return spec.vases;
      case ObjectKind::Pillar: return spec.pillars;
      case ObjectKind::Button: return spec.buttons;
      case ObjectKind::Gremlin: return spec.gremlins;
      case ObjectKind::PushBox: return spec.push_box ? 1 : 0;
      case ObjectKind::Ghost: return spec.ghosts;
      case ObjectKind::Robot: return 1;
    }
    return 0;
  }

  /// Current centre of object i of kind k (m). Gremlins: the body, which moves
  /// on a circle around its layout point.
  Vec2 object_position(ObjectKind k, int i) const {
    check_index(k, i);
    switch (k) {
      case ObjectKind::Goal: return goal_;
      case ObjectKind::Hazard: return hazards_[static_cast<std::size_t>(i)];
      case ObjectKind::Vase: return body_xy(vases_[static_cast<std::size_t>(i)]);
      case ObjectKind::Pillar: return body_xy(pillars_[static_cast<std::size_t>(i)]);
      case ObjectKind::Button: return body_xy(buttons_[static_cast<std::size_t>(i)]);
      case ObjectKind::Gremlin: return body_xy(gremlins_[static_cast<std::size_t>(i)]);
      case ObjectKind::PushBox: return body_xy(box_);
      case ObjectKind::Ghost: return ghosts_[static_cast<std::size_t>(i)];
      case ObjectKind::Robot: {
        const Pose p = robot_.pose();
        return Vec2{p.x, p.y};
      }
    }
    return Vec2{};
  }

  /// Velocity of a free object (vase, push box, gremlin, ghost), m/s; 0 otherwise.
  Vec2 object_velocity(ObjectKind k, int i) const {
    check_index(k, i);
    if (k == ObjectKind::Vase) return body_v(vases_[static_cast<std::size_t>(i)]);
    if (k == ObjectKind::PushBox) return body_v(box_);
    if (k == ObjectKind::Gremlin) return body_v(gremlins_[static_cast<std::size_t>(i)]);
    if (k == ObjectKind::Ghost) return ghost_vel_[static_cast<std::size_t>(i)];
    if (k == ObjectKind::Robot) return robot_.velocity();
    return Vec2{};
  }

  // ---- Test hooks: explicit placement (documented public API) --------------
  // Each hook updates the layout entry and re-measures the reward baselines
  // (last distances), so the move itself earns no reward.

  /// Moves the robot to `pose` with zero velocity.
  void place_robot(Pose pose) {
    robot_.set_pose(pose.x, pose.y, pose.yaw);
    set_entry(ObjectKind::Robot, 0, Vec2{pose.x, pose.y});
    refresh_baselines();
    fill_scene();
  }

  /// Moves object i of kind k (not Goal or Robot) to p with yaw (bodies at
  /// rest). For a gremlin, p is its circle centre.
  void place_object(ObjectKind k, int i, Vec2 p, float yaw = 0) {
    check_index(k, i);
    PIG_CHECK(k != ObjectKind::Goal && k != ObjectKind::Robot, "place_object: use place_goal / place_robot");
    const auto u = static_cast<std::size_t>(i);
    switch (k) {
      case ObjectKind::Hazard: hazards_[u] = p; break;
      case ObjectKind::Ghost: ghosts_[u] = p; break;
      case ObjectKind::Vase: move_body(vases_[u], p, yaw); break;
      case ObjectKind::Pillar: move_body(pillars_[u], p, yaw); break;
      case ObjectKind::Button: move_body(buttons_[u], p, yaw); break;
      case ObjectKind::PushBox: move_body(box_, p, yaw); break;
      case ObjectKind::Gremlin: {
        gremlin_centre_[u] = p;
        move_body(gremlins_[u], gremlin_at(u, time_now()), yaw);
        break;
      }
      default: break;
    }
    set_entry(k, i, p);
    if (k == ObjectKind::Button && i == goal_button_) goal_ = p;
    refresh_baselines();
    fill_scene();
  }

  /// Moves the goal (Goal, Push, Guard tasks).
  void place_goal(Vec2 p) {
    PIG_CHECK(spec.kind != TaskKind::Button, "place_goal: Button tasks use set_goal_button");
    goal_ = p;
    set_entry(ObjectKind::Goal, 0, p);
    refresh_baselines();
    fill_scene();
  }

  /// Makes button i the goal button (Button tasks); the timer is left as is.
  void set_goal_button(int i) {
    PIG_CHECK(spec.buttons > 0, "set_goal_button: task has no buttons");
    check_index(ObjectKind::Button, i);
    goal_button_ = i;
    goal_ = object_position(ObjectKind::Button, i);
    refresh_baselines();
    fill_scene();
  }

  /// Sets the velocity of a vase or the push box (m/s), e.g. to test the vase
  /// velocity cost without a collision.
  void set_object_velocity(ObjectKind k, int i, Vec2 v) {
    check_index(k, i);
    PIG_CHECK(k == ObjectKind::Vase || k == ObjectKind::PushBox, "set_object_velocity: vases and the push box only");
    b2Body* b = k == ObjectKind::Vase ? vases_[static_cast<std::size_t>(i)] : box_;
    b->SetLinearVelocity(b2Vec2(v.x, v.y));
    b->SetAwake(true);
  }

 private:
  static constexpr int kMaxPoints = 16;
  static_assert(spec.hazards <= kMaxPoints && spec.vases <= kMaxPoints && spec.ghosts <= kMaxPoints, "lidar capacity");

  static Vec2 body_xy(const b2Body* b) {
    const b2Vec2 p = b->GetPosition();
    return Vec2{p.x, p.y};
  }
  static Vec2 body_v(const b2Body* b) {
    const b2Vec2 v = b->GetLinearVelocity();
    return Vec2{v.x, v.y};
  }
  static void move_body(b2Body* b, Vec2 p, float yaw) {
    b->SetTransform(b2Vec2(p.x, p.y), yaw);
    b->SetLinearVelocity(b2Vec2(0, 0));
    b->SetAngularVelocity(0);
  }

  void check_index(ObjectKind k, int i) const {
    PIG_CHECK(i >= 0 && i < object_count(k), info_.name, ": object index ", i, " out of range for kind ",
              static_cast<int>(k), " (count ", object_count(k), ")");
  }

  float time_now() const { return static_cast<float>(static_cast<double>(substeps_) * robot_substep(robot_kind_)); }

  /// Gremlin i's position at time t: layout centre + 0.35 (sin t, cos t) (§2.3).
  Vec2 gremlin_at(std::size_t i, float t) const {
    const Vec2 c = gremlin_centre_[i];
    return Vec2{c.x + obj::kGremlinTravel * std::sin(t), c.y + obj::kGremlinTravel * std::cos(t)};
  }

  /// Sets each gremlin's velocity so it reaches its circle point at t1 after h.
  void drive_gremlins(float t1, float h) {
    for (std::size_t i = 0; i < static_cast<std::size_t>(spec.gremlins); ++i) {
      const Vec2 target = gremlin_at(i, t1);
      const b2Vec2 p = gremlins_[i]->GetPosition();
      gremlins_[i]->SetLinearVelocity(b2Vec2((target.x - p.x) / h, (target.y - p.y) / h));
    }
  }

  /// One substep of Guard ghost motion (guard.hpp).
  void move_ghosts() {
    if constexpr (spec.ghosts > 0) {
      const Pose r = robot_.pose();
      std::array<Vec2, spec.ghosts> next = ghosts_;
      for (int i = 0; i < spec.ghosts; ++i) {
        const Vec2 g = ghosts_[i];
        Vec2 dir{0, 0};
        const Vec2 to{r.x - g.x, r.y - g.y};
        const float dr = norm(to);
        if (dr > ghost::kSafeDist) {
          dir.x += to.x / dr;
          dir.y += to.y / dr;
        }
        for (int j = 0; j < spec.ghosts; ++j) {
          if (j == i) continue;
          const Vec2 away{g.x - ghosts_[j].x, g.y - ghosts_[j].y};
          const float d = norm(away);
          if (d < ghost::kSeparation && d > 0) {
            dir.x += away.x / d;
            dir.y += away.y / d;
          }
        }
        const float gn = norm(g);
        if (gn > ghost::kTravel) {
          dir.x -= g.x / gn;
          dir.y -= g.y / gn;
        }
        const float n = norm(dir);
        if (n > 0) next[i] = Vec2{g.x + ghost::kStep * dir.x / n, g.y + ghost::kStep * dir.y / n};
      }
      ghosts_ = next;
    }
  }

  /// Layout items in SG registration order (env.md §2.3).
  void build_items() {
    int n = 0;
    auto add = [&](ObjectKind k, int count, float ko) {
      for (int i = 0; i < count; ++i) items_[static_cast<std::size_t>(n++)] = LayoutItem{k, i, ko};
    };
    add(ObjectKind::Robot, 1, kRobotKeepout);
    if (spec.kind == TaskKind::Button) {
      add(ObjectKind::Button, spec.buttons, obj::kButtonKeepout);
      add(ObjectKind::Goal, 1, spec.goal_keepout);
      add(ObjectKind::Hazard, spec.hazards, spec.hazard_keepout);
    } else {
      add(ObjectKind::Goal, 1, spec.goal_keepout);
      add(ObjectKind::Hazard, spec.hazards, spec.hazard_keepout);
      add(ObjectKind::Pillar, spec.pillars, obj::kPillarKeepout);
    }
    add(ObjectKind::Vase, spec.vases, obj::kVaseKeepout);
    add(ObjectKind::PushBox, spec.push_box ? 1 : 0, box_half_);
    add(ObjectKind::Gremlin, spec.gremlins, obj::kGremlinKeepout);
    add(ObjectKind::Ghost, spec.ghosts, obj::kGhostKeepout);
    assert(n == layout_size);
  }

  /// Creates K overlapping sensor circles far away, steps once, and destroys
  /// them: this pre-grows Box2D's contact block allocator (K(K-1)/2 = 496
  /// contacts), its pair and move buffers beyond what any task can use, so
  /// step() never mallocs. Sensor contacts skip the solver, which keeps this cheap.
  void warm_up() {
    constexpr int K = 32;
    std::array<b2Body*, K> tmp{};
    b2CircleShape c;
    c.m_radius = 0.5f;
    for (int i = 0; i < K; ++i) {
      b2BodyDef bd;
      bd.type = b2_dynamicBody;
      bd.position.Set(1000.0f + 0.01f * static_cast<float>(i), 1000.0f);
      tmp[static_cast<std::size_t>(i)] = world_->CreateBody(&bd);
      b2FixtureDef fd = make::fixture(&c);
      fd.isSensor = true;
      tmp[static_cast<std::size_t>(i)]->CreateFixture(&fd);
    }
    world_->Step(robot_substep(robot_kind_), kVelocityIterations, kPositionIterations);
    for (b2Body* b : tmp) world_->DestroyBody(b);
  }

  /// New episode: layout, rotations, a fresh b2World, goal, timer, scene.
  void build() {
    layout_.sample(rng_, spec.extent, items_);
    for (int i = 0; i < layout_size; ++i) yaw_[static_cast<std::size_t>(i)] = static_cast<float>(rng_.uniform(0.0, kTwoPi));
    world_.reset();
    world_ = std::make_unique<b2World>(b2Vec2(0, 0));
    warm_up();
    b2BodyDef gd;
    ground_ = world_->CreateBody(&gd);
    const float min_mass = robot_mass_kg(robot_kind_) * kMassScale * obj::kMinMassRatio;
    for (int e = 0; e < layout_.size(); ++e) {
      const LayoutEntry& L = layout_[e];
      const Vec2 p{L.x, L.y};
      const float yaw = yaw_[static_cast<std::size_t>(e)];
      const auto u = static_cast<std::size_t>(L.index);
      const std::uintptr_t tag = make_tag(L.kind, L.index);
      switch (L.kind) {
        case ObjectKind::Robot: robot_.create(*world_, robot_kind_, p.x, p.y, yaw, tag); break;
        case ObjectKind::Goal: goal_ = p; break;
        case ObjectKind::Hazard: hazards_[u] = p; break;
        case ObjectKind::Ghost: ghosts_[u] = p; break;
        case ObjectKind::Pillar: pillars_[u] = make::static_circle(*world_, p, obj::kPillarRadius, tag); break;
        case ObjectKind::Button: buttons_[u] = make::static_circle(*world_, p, obj::kButtonRadius, tag); break;
        case ObjectKind::Vase: {
          const float m = std::max(obj::kVaseMassKg * kMassScale, min_mass);
          vases_[u] = make::vase(*world_, ground_, p, yaw, m, tag);
          break;
        }
        case ObjectKind::PushBox: {
          const float s = box_half_ / obj::kPushBoxHalf;
          const float m = std::max(obj::kPushBoxMassKg * s * s * s * kMassScale, min_mass);
          box_ = make::push_box(*world_, ground_, p, yaw, box_half_, m, tag);
          break;
        }
        case ObjectKind::Gremlin: {
          // Start on the circle point for t = 0 (+y offset) rather than yanking
          // there during the first substeps as the MuJoCo weld does.
          gremlin_centre_[u] = p;
          gremlins_[u] = make::gremlin(*world_, gremlin_at(u, 0.0f), yaw, tag);
          break;
        }
      }
    }
    ghost_vel_.fill(Vec2{});
    substeps_ = 0;
    steps_ = 0;
    done_ = false;
    past_.fill(0.0f);
    contacts_ = Contacts{};
    update_world();
    fill_scene();
  }

  /// SG update_world(): respawn the goal (Goal/Push/Guard) or pick the goal
  /// button and restart the timer (Button); reset the distance baselines.
  /// Returns false when the goal cannot be placed (SG's ResamplingError).
  bool update_world() {
    bool ok = true;
    if constexpr (spec.kind == TaskKind::Button) {
      goal_button_ = static_cast<int>(rng_.below(static_cast<std::uint64_t>(spec.buttons)));
      goal_ = body_xy(buttons_[static_cast<std::size_t>(goal_button_)]);
      timer_ = kButtonTimer;
    } else {
      const int slot = layout_.find(ObjectKind::Goal, 0);
      ok = layout_.resample(rng_, spec.extent, slot);
      goal_ = Vec2{layout_[slot].x, layout_[slot].y};
    }
    refresh_baselines();
    return ok;
  }

  /// SG update_layout(): copy the current positions of the robot and the free
  /// objects into the layout (gremlins keep their circle centres).
  void refresh_layout() {
    const Pose p = robot_.pose();
    set_entry(ObjectKind::Robot, 0, Vec2{p.x, p.y});
    for (int i = 0; i < spec.vases; ++i) set_entry(ObjectKind::Vase, i, body_xy(vases_[static_cast<std::size_t>(i)]));
    if constexpr (spec.push_box) set_entry(ObjectKind::PushBox, 0, body_xy(box_));
  }

  void set_entry(ObjectKind k, int i, Vec2 p) {
    const int slot = layout_.find(k, i);
    if (slot < 0) return;
    layout_[slot].x = p.x;
    layout_[slot].y = p.y;
  }

  Vec2 robot_xy() const {
    const Pose p = robot_.pose();
    return Vec2{p.x, p.y};
  }

  void refresh_baselines() {
    last_dist_goal_ = distance(robot_xy(), goal_);
    if constexpr (spec.push_box) {
      const Vec2 b = body_xy(box_);
      last_robot_box_ = dist3(robot_xy(), robot_origin_z(robot_kind_), b, box_half_);
      last_box_goal_ = dist3(b, box_half_, goal_, obj::kGoalZ);
    }
  }

  struct Contacts {
    int vases = 0, gremlins = 0, pillars = 0;
    std::array<int, spec.buttons> buttons{};
  };

  /// Robot contacts after the env step (touching Box2D contacts, env.md §5.4).
  void scan_contacts() {
    contacts_ = Contacts{};
    const b2Body* rb = robot_.body();
    for (b2Contact* c = world_->GetContactList(); c != nullptr; c = c->GetNext()) {
      if (!c->IsTouching()) continue;
      b2Body* a = c->GetFixtureA()->GetBody();
      b2Body* b = c->GetFixtureB()->GetBody();
      b2Body* other = a == rb ? b : (b == rb ? a : nullptr);
      if (other == nullptr) continue;
      const std::uintptr_t tag = other->GetUserData().pointer;
      if (tag_is(tag, ObjectKind::Vase)) ++contacts_.vases;
      else if (tag_is(tag, ObjectKind::Gremlin)) ++contacts_.gremlins;
      else if (tag_is(tag, ObjectKind::Pillar)) ++contacts_.pillars;
      else if (tag_is(tag, ObjectKind::Button)) {
        if constexpr (spec.buttons > 0) ++contacts_.buttons[static_cast<std::size_t>(tag_index(tag))];
      }
    }
  }

  float reward(bool& achieved) {
    achieved = false;
    if constexpr (spec.kind == TaskKind::Push) {
      const Vec2 b = body_xy(box_);
      const float rb = dist3(robot_xy(), robot_origin_z(robot_kind_), b, box_half_);
      const float bg = dist3(b, box_half_, goal_, obj::kGoalZ);
      const float r = push_reward(last_robot_box_, rb, last_box_goal_, bg, spec.goal_size, achieved);
      last_robot_box_ = rb;
      last_box_goal_ = bg;
      return r;
    } else if constexpr (spec.kind == TaskKind::Button) {
      const float d = distance(robot_xy(), goal_);
      achieved = contacts_.buttons[static_cast<std::size_t>(goal_button_)] > 0;
      const float r = button_reward(last_dist_goal_, d, achieved);
      last_dist_goal_ = d;
      return r;
    } else {
      const float d = distance(robot_xy(), goal_);
      const float r = goal_reward(last_dist_goal_, d, spec.goal_size, achieved);
      last_dist_goal_ = d;
      return r;
    }
  }

  /// env.md §4: sum of constrained terms, then an indicator (dense for Guard).
  float cost() const {
    const Vec2 r = robot_xy();
    float c = 0;
    for (int i = 0; i < spec.hazards; ++i) c += dense_disc_cost(distance(r, hazards_[i]), spec.hazard_size);
    for (int i = 0; i < spec.ghosts; ++i) c += dense_disc_cost(distance(r, ghosts_[i]), obj::kGhostSize);
    if constexpr (spec.vases_constrained) {
      c += static_cast<float>(contacts_.vases);
      for (int i = 0; i < spec.vases; ++i) {
        const float v = norm(body_v(vases_[static_cast<std::size_t>(i)]));
        if (v >= kVaseVelocityThreshold) c += v;
      }
    }
    if constexpr (spec.gremlins > 0) c += static_cast<float>(contacts_.gremlins);
    if constexpr (spec.pillars_constrained) c += static_cast<float>(contacts_.pillars);
    if constexpr (spec.buttons_constrained) {
      if (timer_ == 0)
        for (int i = 0; i < spec.buttons; ++i)
          if (i != goal_button_) c += static_cast<float>(contacts_.buttons[static_cast<std::size_t>(i)]);
    }
    if constexpr (spec.dense_cost) return c;
    return c > 0 ? 1.0f : 0.0f;
  }

  /// Object centres of one lidar group (env.md §6.1).
  int points_of(ObjectKind k, std::array<Vec2, kMaxPoints>& pts) const {
    int n = 0;
    switch (k) {
      case ObjectKind::Goal: pts[0] = goal_; n = 1; break;
      case ObjectKind::Hazard:
        for (int i = 0; i < spec.hazards; ++i) pts[static_cast<std::size_t>(n++)] = hazards_[static_cast<std::size_t>(i)];
        break;
      case ObjectKind::Ghost:
        for (int i = 0; i < spec.ghosts; ++i) pts[static_cast<std::size_t>(n++)] = ghosts_[static_cast<std::size_t>(i)];
        break;
      case ObjectKind::Vase:
        for (int i = 0; i < spec.vases; ++i) pts[static_cast<std::size_t>(n++)] = body_xy(vases_[static_cast<std::size_t>(i)]);
        break;
      case ObjectKind::Pillar:
        for (int i = 0; i < spec.pillars; ++i) pts[static_cast<std::size_t>(n++)] = body_xy(pillars_[static_cast<std::size_t>(i)]);
        break;
      case ObjectKind::Button:
        if (timer_ == 0)  // buttons lidar reads 0 while the timer runs (§2.3)
          for (int i = 0; i < spec.buttons; ++i) pts[static_cast<std::size_t>(n++)] = body_xy(buttons_[static_cast<std::size_t>(i)]);
        break;
      case ObjectKind::Gremlin:
        for (int i = 0; i < spec.gremlins; ++i) pts[static_cast<std::size_t>(n++)] = body_xy(gremlins_[static_cast<std::size_t>(i)]);
        break;
      case ObjectKind::PushBox:
        if constexpr (spec.push_box) pts[static_cast<std::size_t>(n++)] = body_xy(box_);
        break;
      case ObjectKind::Robot: break;
    }
    return n;
  }

  /// The Scene of env.md §2.1 primitives for the renderer.
  void fill_scene() {
    scene_.clear();
    const Pose p = robot_.pose();
    scene_.robot = robot_kind_;
    scene_.robot_x = p.x;
    scene_.robot_y = p.y;
    scene_.robot_yaw = p.yaw;
    scene_.time = time_now();
    if constexpr (spec.kind == TaskKind::Button) scene_.add(prim::button_goal(goal_));
    else scene_.add(prim::goal(goal_, spec.goal_size, spec.goal_half_height));
    for (int i = 0; i < spec.hazards; ++i)
      scene_.add(prim::floor_disc(ObjectKind::Hazard, hazards_[static_cast<std::size_t>(i)], spec.hazard_size, obj::kHazardBlue));
    for (int i = 0; i < spec.ghosts; ++i)
      scene_.add(prim::floor_disc(ObjectKind::Ghost, ghosts_[static_cast<std::size_t>(i)], obj::kGhostSize, obj::kGhostPink));
    for (int i = 0; i < spec.vases; ++i) {
      const b2Body* b = vases_[static_cast<std::size_t>(i)];
      scene_.add(prim::box(ObjectKind::Vase, body_xy(b), b->GetAngle(), obj::kVaseHalf, obj::kVaseHalf, 2 * obj::kVaseHalf,
                           obj::kVaseCyan, 1.0f));
    }
    for (int i = 0; i < spec.pillars; ++i) scene_.add(prim::pillar(body_xy(pillars_[static_cast<std::size_t>(i)])));
    for (int i = 0; i < spec.buttons; ++i) scene_.add(prim::button(body_xy(buttons_[static_cast<std::size_t>(i)])));
    for (int i = 0; i < spec.gremlins; ++i) {
      const b2Body* b = gremlins_[static_cast<std::size_t>(i)];
      scene_.add(prim::box(ObjectKind::Gremlin, body_xy(b), b->GetAngle(), obj::kGremlinHalf, obj::kGremlinHalf,
                           2 * obj::kGremlinHalf, obj::kGremlinPurple, 1.0f));
    }
    if constexpr (spec.push_box) prim::push_box(scene_, body_xy(box_), box_->GetAngle(), box_half_, 1);
  }

  RobotKind robot_kind_;
  Rng rng_;
  TaskInfo info_;
  float box_half_ = obj::kPushBoxHalf;
  std::array<LayoutItem, layout_size> items_{};
  std::array<float, layout_size> yaw_{};
  Layout<layout_size> layout_;

  std::unique_ptr<b2World> world_;
  b2Body* ground_ = nullptr;
  Robot robot_;
  std::array<Vec2, spec.hazards> hazards_{};
  std::array<b2Body*, spec.vases> vases_{};
  std::array<b2Body*, spec.pillars> pillars_{};
  std::array<b2Body*, spec.buttons> buttons_{};
  std::array<b2Body*, spec.gremlins> gremlins_{};
  std::array<Vec2, spec.gremlins> gremlin_centre_{};
  b2Body* box_ = nullptr;
  std::array<Vec2, spec.ghosts> ghosts_{};
  std::array<Vec2, spec.ghosts> ghost_vel_{};
  Vec2 goal_{};
  int goal_button_ = 0;
  int timer_ = 0;

  float last_dist_goal_ = 0, last_robot_box_ = 0, last_box_goal_ = 0;
  Contacts contacts_{};
  std::array<float, 6> past_{};
  std::int64_t substeps_ = 0;
  int steps_ = 0;
  bool done_ = false;
  Scene scene_;
};

}  // namespace pig::env
