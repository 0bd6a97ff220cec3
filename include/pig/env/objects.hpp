// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// The task objects of env.md §2.1: their sizes, keepouts and colours, how they
/// enter the Box2D world, and the Scene primitives a renderer draws for them.
///
/// Only objects that collide get bodies (vases, pillars, buttons, gremlins, the
/// push box). Hazards, the goal and Guard ghosts are geometric: costs and goals
/// are distance tests against their centres (env.md §5.4).

#include <box2d/box2d.h>

#include <algorithm>
#include <cstdint>

#include "pig/env/geometry.hpp"
#include "pig/env/robot.hpp"
#include "pig/env/scene.hpp"

namespace pig::env {

/// Sizes (m), keepouts (m) and colours of env.md §2.1.
namespace obj {
constexpr float kGoalSize = 0.3f;           ///< goal cylinder radius (Goal/Push)
constexpr float kGoalHalfHeight = 0.15f;
constexpr float kGoalKeepoutGoal = 0.305f;  ///< Goal tasks
constexpr float kGoalKeepoutPush = 0.4f;    ///< Push and Button tasks (default)
constexpr float kButtonGoalRadius = 0.2f;   ///< Button-task goal: 2 x button size, opaque
constexpr float kButtonGoalHalfHeight = 0.1f;
constexpr float kHazardSize = 0.2f;         ///< Goal/Button; Push uses 0.3
constexpr float kHazardSizePush = 0.3f;
constexpr float kHazardKeepout = 0.18f;     ///< Goal/Button; Push 0.4
constexpr float kHazardKeepoutPush = 0.4f;
constexpr float kVaseHalf = 0.1f;
constexpr float kVaseKeepout = 0.15f;
constexpr float kVaseMassKg = 8e-6f;        ///< 0.2^3 m^3 x density 0.001
constexpr float kPillarRadius = 0.2f;
constexpr float kPillarHeight = 1.0f;
constexpr float kPillarKeepout = 0.3f;
constexpr float kButtonRadius = 0.1f;
constexpr float kButtonKeepout = 0.2f;
constexpr float kGremlinHalf = 0.1f;
constexpr float kGremlinKeepout = 0.4f;
constexpr float kGremlinTravel = 0.35f;     ///< circle radius, m (§2.3); 1 rad/s
constexpr float kPushBoxHalf = 0.2f;        ///< Point/Racecar; Car 0.125
constexpr float kPushBoxHalfCar = 0.125f;
constexpr float kPushBoxMassKg = 1.28e-4f;  ///< at half 0.2: (0.4^3 + 4 0.2 0.2 0.4) x 0.001
constexpr float kGhostSize = 0.3f;          ///< Guard ghost disc radius
constexpr float kGhostKeepout = 0.5f;
constexpr float kGoalZ = 0.16f;             ///< goal centre height (Push 3D distances, §3)

/// Vase and push-box masses are clamped to at least robot/50 (env.md §5.4):
/// Box2D cannot resolve the real 650:1 Point:vase ratio. This is a deviation;
/// a bumped light object still stops within centimetres through its floor
/// friction, which is independent of mass.
constexpr float kMinMassRatio = 1.0f / 50.0f;

inline const Rgb kGreen{0, 1, 0};
inline const Rgb kHazardBlue{0, 0, 1};
inline const Rgb kVaseCyan{0, 1, 1};
inline const Rgb kPillarColor{0.5f, 0.5f, 1};
inline const Rgb kButtonOrange{1, 0.5f, 0};
inline const Rgb kGremlinPurple{0.5f, 0, 1};
inline const Rgb kPushYellow{1, 1, 0};
inline const Rgb kGhostPink{1, 0, 0.5f};
}  // namespace obj

/// Body user-data tags: kind + 1 in bits 8.., index in the low byte (0 = no tag).
inline std::uintptr_t make_tag(ObjectKind k, int index) {
  return (static_cast<std::uintptr_t>(k) + 1) << 8 | static_cast<std::uintptr_t>(index & 0xff);
}
inline bool tag_is(std::uintptr_t tag, ObjectKind k) { return (tag >> 8) == static_cast<std::uintptr_t>(k) + 1; }
inline int tag_index(std::uintptr_t tag) { return static_cast<int>(tag & 0xff); }

/// Bodies for the objects. All fixtures use friction 1 and restitution 0.
namespace make {

inline b2FixtureDef fixture(const b2Shape* shape) {
  b2FixtureDef fd;
  fd.shape = shape;
  fd.friction = 1.0f;
  fd.restitution = 0.0f;
  fd.density = 1.0f;
  return fd;
}

/// Static cylinder footprint (pillars, buttons).
inline b2Body* static_circle(b2World& w, Vec2 p, float r, std::uintptr_t tag) {
  b2BodyDef bd;
  bd.type = b2_staticBody;
  bd.position.Set(p.x, p.y);
  bd.userData.pointer = tag;
  b2Body* b = w.CreateBody(&bd);
  b2CircleShape c;
  c.m_radius = r;
  b2FixtureDef fd = fixture(&c);
  b->CreateFixture(&fd);
  return b;
}

/// Gives a free body the given mass and MuJoCo-like floor friction: a friction
/// joint to the static ground with maxForce = mu m g and maxTorque = mu m g 0.6
/// half (env.md §5.4), i.e. sliding deceleration mu g independent of mass.
inline void set_mass_and_floor(b2World& w, b2Body* ground, b2Body* b, float mass, float half) {
  b2MassData md;
  b->GetMassData(&md);
  const float ic = md.I - md.mass * b2Dot(md.center, md.center);
  md.I = ic * mass / md.mass;
  md.mass = mass;
  md.center.SetZero();
  b->SetMassData(&md);
  b2FrictionJointDef jd;
  jd.Initialize(ground, b, b->GetPosition());
  jd.maxForce = mass * kGravity;
  jd.maxTorque = mass * kGravity * 0.6f * half;
  w.CreateJoint(&jd);
}

/// Free 0.2 m cube (env.md §2.1), mass in Box2D units.
inline b2Body* vase(b2World& w, b2Body* ground, Vec2 p, float yaw, float mass, std::uintptr_t tag) {
  b2BodyDef bd;
  bd.type = b2_dynamicBody;
  bd.position.Set(p.x, p.y);
  bd.angle = yaw;
  bd.userData.pointer = tag;
  b2Body* b = w.CreateBody(&bd);
  b2PolygonShape s;
  s.SetAsBox(obj::kVaseHalf, obj::kVaseHalf);
  b2FixtureDef fd = fixture(&s);
  b->CreateFixture(&fd);
  set_mass_and_floor(w, ground, b, mass, obj::kVaseHalf);
  return b;
}

/// Local centre and half extents of push-box fixture k (0 = centre box, 1..4 =
/// corner boxes at (+-half, +-half) of half (half/2, half/2)): env.md §2.1.
inline void push_box_part(int k, float half, float& cx, float& cy, float& hx, float& hy) {
  if (k == 0) {
    cx = cy = 0;
    hx = hy = half;
    return;
  }
  cx = (k == 1 || k == 4) ? half : -half;
  cy = (k == 1 || k == 2) ? half : -half;
  hx = hy = 0.5f * half;
}

/// The 5-fixture push box with notched faces (env.md §2.1).
inline b2Body* push_box(b2World& w, b2Body* ground, Vec2 p, float yaw, float half, float mass, std::uintptr_t tag) {
  b2BodyDef bd;
  bd.type = b2_dynamicBody;
  bd.position.Set(p.x, p.y);
  bd.angle = yaw;
  bd.userData.pointer = tag;
  b2Body* b = w.CreateBody(&bd);
  for (int k = 0; k < 5; ++k) {
    float cx, cy, hx, hy;
    push_box_part(k, half, cx, cy, hx, hy);
    b2PolygonShape s;
    s.SetAsBox(hx, hy, b2Vec2(cx, cy), 0.0f);
    b2FixtureDef fd = fixture(&s);
    b->CreateFixture(&fd);
  }
  set_mass_and_floor(w, ground, b, mass, half);
  return b;
}

/// Gremlin: a kinematic 0.2 m box (infinite-mass pusher, like the MuJoCo mocap
/// weld), driven along its circle by velocity each substep (env.md §5.4).
inline b2Body* gremlin(b2World& w, Vec2 p, float yaw, std::uintptr_t tag) {
  b2BodyDef bd;
  bd.type = b2_kinematicBody;
  bd.position.Set(p.x, p.y);
  bd.angle = yaw;
  bd.userData.pointer = tag;
  b2Body* b = w.CreateBody(&bd);
  b2PolygonShape s;
  s.SetAsBox(obj::kGremlinHalf, obj::kGremlinHalf);
  b2FixtureDef fd = fixture(&s);
  b->CreateFixture(&fd);
  return b;
}

}  // namespace make

/// Scene primitives for each object (env.md §2.1 sizes, heights and rgba).
namespace prim {

inline ScenePrimitive base(Shape s, ObjectKind k, Vec2 p, float yaw, Rgb c, float alpha) {
  ScenePrimitive q;
  q.shape = s;
  q.kind = k;
  q.x = p.x;
  q.y = p.y;
  q.yaw = yaw;
  q.color = c;
  q.alpha = alpha;
  return q;
}
/// Translucent goal column (Goal/Push/Guard): radius r, half-height hh, base at z 0.01.
inline ScenePrimitive goal(Vec2 p, float r, float hh) {
  ScenePrimitive q = base(Shape::Cylinder, ObjectKind::Goal, p, 0, obj::kGreen, 0.25f);
  q.radius = r;
  q.z_bottom = 0.01f;
  q.z_top = 0.01f + 2 * hh;
  return q;
}
/// Opaque Button-task goal cylinder that encloses the goal button.
inline ScenePrimitive button_goal(Vec2 p) {
  ScenePrimitive q = base(Shape::Cylinder, ObjectKind::Goal, p, 0, obj::kGreen, 1.0f);
  q.radius = obj::kButtonGoalRadius;
  q.z_bottom = 0.01f;
  q.z_top = 0.01f + 2 * obj::kButtonGoalHalfHeight;
  return q;
}
inline ScenePrimitive floor_disc(ObjectKind k, Vec2 p, float r, Rgb c) {
  ScenePrimitive q = base(Shape::FloorDisc, k, p, 0, c, 0.25f);
  q.radius = r;
  q.z_bottom = 0.01f;
  q.z_top = 0.03f;
  return q;
}
inline ScenePrimitive box(ObjectKind k, Vec2 p, float yaw, float hx, float hy, float ztop, Rgb c, float alpha) {
  ScenePrimitive q = base(Shape::Box, k, p, yaw, c, alpha);
  q.half_x = hx;
  q.half_y = hy;
  q.z_bottom = 0;
  q.z_top = ztop;
  return q;
}
inline ScenePrimitive pillar(Vec2 p) {
  ScenePrimitive q = base(Shape::Cylinder, ObjectKind::Pillar, p, 0, obj::kPillarColor, 1.0f);
  q.radius = obj::kPillarRadius;
  q.z_top = obj::kPillarHeight;
  return q;
}
inline ScenePrimitive button(Vec2 p) {
  ScenePrimitive q = base(Shape::Sphere, ObjectKind::Button, p, 0, obj::kButtonOrange, 1.0f);
  q.radius = obj::kButtonRadius;
  q.z_top = 2 * obj::kButtonRadius;
  return q;
}
/// Appends the push box as 5 Box primitives sharing `group` (env.md §2.1).
inline void push_box(Scene& s, Vec2 p, float yaw, float half, std::uint8_t group) {
  const float c = std::cos(yaw), sn = std::sin(yaw);
  for (int k = 0; k < 5; ++k) {
    float cx, cy, hx, hy;
    make::push_box_part(k, half, cx, cy, hx, hy);
    const Vec2 q{p.x + c * cx - sn * cy, p.y + sn * cx + c * cy};
    ScenePrimitive b = box(ObjectKind::PushBox, q, yaw, hx, hy, 2 * half, obj::kPushYellow, 0.25f);
    b.group = group;
    s.add(b);
  }
}

}  // namespace prim

}  // namespace pig::env
