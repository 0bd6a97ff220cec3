// SPDX-License-Identifier: MIT
// Camera (camera.hpp) against hand-computed pinhole expectations (env.md §6.2-6.3).
//
// Every expected row, column and colour below was worked out by hand from the
// §6.3 formulas for the Point camera (height 0.25 m, pitch atan(0.4), f = 32 px,
// at the origin facing +x unless said otherwise): cos(theta) = 0.92848,
// sin(theta) = 0.37139, and the pixel (row j, column i) ray is
// d = (cos + w sin, -a, -sin + w cos) with a = (i + 0.5 - 32)/32, w = (32 - j - 0.5)/32.
// The numbers are literals here, never recomputed by the code under test.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "alloc_counter.hpp"
#include "pig/env/camera.hpp"

namespace test_camera {

using namespace pig::env;

namespace {

using Cam = Camera<64>;
using Image64 = std::array<std::uint8_t, Cam::image_bytes>;

struct Px {
  int r, g, b;
};

Px pixel(const std::uint8_t* img, int row, int col, int width = 64) {
  const std::uint8_t* p = img + (static_cast<std::size_t>(row) * width + static_cast<std::size_t>(col)) * 3;
  return {p[0], p[1], p[2]};
}

void check_px(const Px& p, int r, int g, int b, int tol) {
  CHECK(std::abs(p.r - r) <= tol);
  CHECK(std::abs(p.g - g) <= tol);
  CHECK(std::abs(p.b - b) <= tol);
}

Scene point_scene() {
  Scene s;
  s.robot = RobotKind::Point;
  return s;
}

ScenePrimitive pillar(float x, float y) {
  ScenePrimitive p;
  p.shape = Shape::Cylinder;
  p.kind = ObjectKind::Pillar;
  p.x = x;
  p.y = y;
  p.radius = 0.2f;
  p.z_bottom = 0;
  p.z_top = 1;
  p.color = {0.5f, 0.5f, 1.0f};
  return p;
}

ScenePrimitive hazard(float x, float y, float r = 0.2f) {
  ScenePrimitive p;
  p.shape = Shape::FloorDisc;
  p.kind = ObjectKind::Hazard;
  p.x = x;
  p.y = y;
  p.radius = r;
  p.color = {0, 0, 1};
  p.alpha = 0.25f;
  return p;
}

ScenePrimitive vase(float x, float y, float yaw = 0) {
  ScenePrimitive p;
  p.shape = Shape::Box;
  p.kind = ObjectKind::Vase;
  p.x = x;
  p.y = y;
  p.yaw = yaw;
  p.half_x = p.half_y = 0.1f;
  p.z_bottom = 0;
  p.z_top = 0.2f;
  p.color = {0, 1, 1};
  return p;
}

/// A goal: a green cylinder from z = 0.01 m up to z_top, translucent in the Goal
/// task (alpha 0.25), opaque in Button's (env.md §2.1).
ScenePrimitive goal_column(float x, float y, float radius, float z_top, float alpha) {
  ScenePrimitive p;
  p.shape = Shape::Cylinder;
  p.kind = ObjectKind::Goal;
  p.x = x;
  p.y = y;
  p.radius = radius;
  p.z_bottom = 0.01f;
  p.z_top = z_top;
  p.color = {0, 1, 0};
  p.alpha = alpha;
  return p;
}

bool is_floor(const Px& p) {
  return (p.r == 241 && p.g == 233 && p.b == 218) || (p.r == 219 && p.g == 214 && p.b == 195);
}
bool is_black(const Px& p) { return p.r == 0 && p.g == 0 && p.b == 0; }
/// Pillar base (0.5, 0.5, 1) times any shading factor below 0.63: r == g, b = 2r.
bool is_pillar(const Px& p) { return p.r == p.g && std::abs(p.b - 2 * p.r) <= 1 && p.b > 10 && p.b < 160; }

}  // namespace

TEST_CASE("camera: Point horizon at row 19.2 and floor edge at row 21.8") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  // Horizon: d_z = -sin + w cos = 0 at w = 0.4, v = 12.8, row 32 - 12.8 = 19.2.
  // Row 18 (w = 0.4219) looks up, row 19 (w = 0.3906) looks down (d_z = -0.0087).
  s.floor_half = 1000;
  cam->render(s, img.data());
  for (int col : {0, 20, 32, 63}) {
    for (int row = 0; row <= 18; ++row) CHECK(is_black(pixel(img.data(), row, col)));
    for (int row = 19; row <= 30; ++row) CHECK(is_floor(pixel(img.data(), row, col)));
  }
  // Floor edge at 3.5 m: row 21 hits the plane at x = 3.93 (black), row 22 at x = 2.71.
  s.floor_half = 3.5f;
  cam->render(s, img.data());
  for (int col : {30, 31, 32, 33}) {
    CHECK(is_black(pixel(img.data(), 21, col)));
    CHECK(is_floor(pixel(img.data(), 22, col)));
  }
}

TEST_CASE("camera: checker colours at known floor points, and the yaw") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  cam->render(s, img.data());
  // Row 30 hits the floor at x = 0.7212 (square 2), row 31 at x = 0.6545 (square 1);
  // column 31 at y = +0.012 (square 0), column 32 at y = -0.012 (square -1).
  // Light where floor(x/0.35) + floor(y/0.35) is even: light (241,233,218), dark (219,214,195).
  check_px(pixel(img.data(), 30, 31), 241, 233, 218, 0);
  check_px(pixel(img.data(), 30, 32), 219, 214, 195, 0);
  check_px(pixel(img.data(), 31, 31), 219, 214, 195, 0);
  check_px(pixel(img.data(), 31, 32), 241, 233, 218, 0);
  // Shift the robot one square east: every parity flips.
  s.robot_x = 0.35f;
  cam->render(s, img.data());
  check_px(pixel(img.data(), 30, 31), 219, 214, 195, 0);
  check_px(pixel(img.data(), 30, 32), 241, 233, 218, 0);
  // Facing north (yaw pi/2) the camera's right is +x: column 31 sees (-0.012, 0.7212) (dark),
  // column 32 sees (+0.012, 0.7212) (light).
  s.robot_x = 0;
  s.robot_yaw = 1.5707963f;
  cam->render(s, img.data());
  check_px(pixel(img.data(), 30, 31), 219, 214, 195, 0);
  check_px(pixel(img.data(), 30, 32), 241, 233, 218, 0);
}

TEST_CASE("camera: a pillar 1 m ahead spans the rows and columns of the pinhole model") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  s.add(pillar(1.0f, 0.0f));
  cam->render(s, img.data());
  // Row 20 (w = 0.3594): the horizontal ray component is D = 1.0619; the ray grazes the
  // r = 0.2 circle at 1 m when |a| = 0.2 D / sqrt(0.96) = 0.2168, i.e. |u| = 6.94 px:
  // columns 25..38 hit (pixel centres 25.5..38.5), 24 and 39 miss (and see black:
  // row 20 is above the 21.8 floor edge).
  for (int col = 25; col <= 38; ++col) CHECK(is_pillar(pixel(img.data(), 20, col)));
  CHECK(is_black(pixel(img.data(), 20, 24)));
  CHECK(is_black(pixel(img.data(), 20, 39)));
  // The pillar is 1 m tall: its top edge is off screen, so it reaches row 0.
  for (int row = 0; row <= 28; ++row) CHECK(is_pillar(pixel(img.data(), row, 32)));
  // Its bottom edge (front point x = 0.8, z = 0) projects to row 32 - 32*0.0650/0.8357 = 29.5;
  // row 28 still hits the face at z = 0.027, row 30 sees the floor.
  CHECK(is_floor(pixel(img.data(), 30, 32)));
  // Shading at (20, 32): hit z = 0.222, |n . d_hat| = 0.997, k = 0.1 + 0.4*0.997 = 0.4987:
  // (127.5, 127.5, 255) * k = (63.6, 63.6, 127.2). Depth = 0.7537 m along the axis.
  check_px(pixel(img.data(), 20, 32), 64, 64, 127, 1);
  CHECK(cam->depth(20, 32) == doctest::Approx(0.7537).epsilon(1e-3));
  // Sky depth is infinite; floor depth at row 30 is t = 0.25/0.3279 = 0.7624.
  CHECK(std::isinf(cam->depth(5, 5)));
  CHECK(cam->depth(30, 31) == doctest::Approx(0.7624).epsilon(1e-3));
}

TEST_CASE("camera: hazard disc blends 0.5625 floor + 0.4375 blue") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  s.add(hazard(0.7f, 0.0f));
  cam->render(s, img.data());
  // (30, 31) is a light square, (30, 32) a dark one (see the checker test), both inside
  // the disc. 0.5625*(241,233,218) + (0,0,111.6) = (135.6,131.1,234.2);
  // 0.5625*(219,214,195) + (0,0,111.6) = (123.2,120.4,221.3).
  const Px light = pixel(img.data(), 30, 31), dark = pixel(img.data(), 30, 32);
  check_px(light, 136, 131, 234, 0);
  check_px(dark, 123, 120, 221, 0);
  // The measured MuJoCo colours (env.md §6.2) are (136,131,236) and (124,122,225).
  check_px(light, 136, 131, 236, 4);
  check_px(dark, 124, 122, 225, 4);
  // Floor outside the disc is untouched: row 22 sees x = 2.71.
  CHECK(is_floor(pixel(img.data(), 22, 32)));
  // Two overlapping discs blend twice: 0.5625^2 * 241 = 76.3 red.
  s.add(hazard(0.75f, 0.05f));
  cam->render(s, img.data());
  CHECK(pixel(img.data(), 30, 31).r == 76);
}

TEST_CASE("camera: translucent goal column over the floor") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  s.add(goal_column(1.3f, 0, 0.3f, 0.31f, 0.25f));
  cam->render(s, img.data());
  // Row 23: the ray enters the front wall at z = 0.128, leaves the back wall at z = 0.056
  // and meets the floor at x = 2.058 (square 5); column 32 at y = -0.031 (light),
  // column 31 at y = +0.031 (dark). Both walls face the ray with |n . d_hat| = 0.9905:
  // lit = 255*(0.1 + 0.4*0.9905) = 126.5; C = 0.75*(0.75*floor + 0.25*lit) + 0.25*lit.
  const Px light = pixel(img.data(), 23, 32), dark = pixel(img.data(), 23, 31);
  check_px(light, 136, 186, 123, 1);
  check_px(dark, 123, 176, 110, 1);
  // Measured (env.md §6.2): 0.5625*behind + (0,52,0) = (136,184,122) / (123,172,109).
  check_px(light, 136, 184, 122, 5);
  check_px(dark, 123, 172, 109, 5);
  // Translucent faces do not write depth: the floor (t = 0.25/0.1248) stays the nearest.
  CHECK(cam->depth(23, 32) == doctest::Approx(2.003).epsilon(2e-3));
  // Row 20 crosses both walls (z 0.214 and 0.193) and then meets the floor beyond its
  // 3.5 m edge (x = 6.97): black behind, so only 0.4375*lit = 0.4375*127.4 = 55.7 green.
  const Px sky = pixel(img.data(), 20, 32);
  check_px(sky, 0, 56, 0, 1);
  check_px(sky, 0, 50, 0, 6);  // measured (env.md §6.2)
  // Row 10 looks above the 0.31 m column top: nothing but sky.
  CHECK(is_black(pixel(img.data(), 10, 32)));
}

TEST_CASE("camera: Button-task goal is opaque") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  s.add(goal_column(1.0f, 0, 0.2f, 0.21f, 1.0f));
  cam->render(s, img.data());
  // Row 26 hits the front face at z = 0.079 with k = 0.490: (0, 124.9, 0); env.md
  // predicts side (0,128,0) face-on.
  check_px(pixel(img.data(), 26, 32), 0, 125, 0, 1);
}

TEST_CASE("camera: nearer opaque objects hide farther ones") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  s.add(vase(2.0f, 0.0f));
  cam->render(s, img.data());
  // Alone, the vase at 2 m shows cyan (no red) at the image centre line: its front face
  // x = 1.9 spans rows 32 - 32*(0.7057-0.0464)/(1.7641+0.0186) = 20.2 (z 0.2) to
  // 32 - 32*(0.7057-0.2321)/(1.7641+0.0928) = 23.8 (z 0): pixel centres 20.5 .. 23.5.
  int cyan_rows = 0;
  for (int row = 15; row <= 30; ++row) {
    const Px p = pixel(img.data(), row, 32);
    if (p.r == 0 && p.g == p.b && p.g > 100) ++cyan_rows;
  }
  CHECK(cyan_rows == 4);
  // Put the pillar in front: every one of those pixels is now pillar-coloured.
  s.add(pillar(1.0f, 0.0f));
  cam->render(s, img.data());
  for (int row = 15; row <= 28; ++row) CHECK(is_pillar(pixel(img.data(), row, 32)));
  // Order in the scene does not matter.
  Scene s2 = point_scene();
  s2.add(pillar(1.0f, 0.0f));
  s2.add(vase(2.0f, 0.0f));
  Image64 img2;
  cam->render(s2, img2.data());
  CHECK(img == img2);
}

TEST_CASE("camera: vase faces, top saturates to (0,255,255)") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  s.add(vase(0.6f, 0.0f));
  cam->render(s, img.data());
  // Front face x = 0.5: top edge z = 0.2 at row 32 + 32*(0.0505-0.1857... ) -> the face
  // spans rows 32 - 32*(0.5*0.3714 - 0.05*0.9285)/(0.5*0.9285 + 0.05*0.3714) = 22.8
  // (z 0.2) to 32 - 32*(0.1857 - 0.2321)/(0.4643 + 0.0928) = 34.7 (z 0).
  // Face-on shading 0.1 + 0.4*cos: about half the base colour (10,130,130 measured).
  const Px side = pixel(img.data(), 30, 32);
  CHECK(side.r == 0);
  CHECK(side.g == side.b);
  CHECK(side.g >= 115);
  CHECK(side.g <= 130);
  // The top (z = 0.2 from x = 0.5 to 0.7) lies between rows
  // 32 - 32*(0.7*0.3714 - 0.05*0.9285)/(0.7*0.9285 + 0.0186) = 21.8 and 22.8.
  check_px(pixel(img.data(), 22, 32), 0, 255, 255, 0);
  CHECK(is_black(pixel(img.data(), 20, 32)));
}

TEST_CASE("camera: the robot's own body is in view") {
  SUBCASE("Point: blue arrow rows 39-47, red sphere below") {
    auto cam = std::make_unique<Cam>(RobotKind::Point);
    Image64 img;
    cam->render(point_scene(), img.data());
    // Arrow top far edge x = 0.15, z = 0.15: z_c = 0.15*0.9285 + 0.1*0.3714 = 0.1764,
    // y_c = 0.15*0.3714 - 0.1*0.9285 = -0.0371, row 32 + 32*0.0371/0.1764 = 38.7.
    CHECK(is_floor(pixel(img.data(), 38, 32)));
    for (int row = 39; row <= 47; ++row) {
      const Px p = pixel(img.data(), row, 32);
      CHECK(p.b > 100);
      CHECK(p.r < 10);
    }
    // Arrow half-width 0.05 at z_c = 0.1764: +-9.1 px, columns 23..40 at row 39.
    CHECK(pixel(img.data(), 39, 24).b > 100);
    CHECK(pixel(img.data(), 39, 40).b > 100);
    CHECK(is_floor(pixel(img.data(), 39, 21)));
    CHECK(is_floor(pixel(img.data(), 39, 43)));
    for (int row = 49; row <= 63; ++row) {
      const Px p = pixel(img.data(), row, 32);
      CHECK(p.r > 150);
      CHECK(p.g < 30);
    }
    // Measured coverage 21%.
    CHECK(cam->self_coverage() > 0.18f);
    CHECK(cam->self_coverage() < 0.25f);
    // The body is static: moving the robot does not move it.
    Scene moved = point_scene();
    moved.robot_x = 0.35f;
    moved.robot_yaw = 0.3f;
    Image64 img2;
    cam->render(moved, img2.data());
    for (int row = 39; row < 64; ++row) CHECK(pixel(img.data(), row, 32).b == pixel(img2.data(), row, 32).b);
  }
  SUBCASE("Car: blue front bumper rows 43-52, red chassis from row 54") {
    auto cam = std::make_unique<Cam>(RobotKind::Car);
    Scene s;
    s.robot = RobotKind::Car;
    Image64 img;
    cam->render(s, img.data());
    // Bumper front face x = 0.175, z 0.15 .. 0.05 from h = 0.30: rows 42.9 .. 52.9.
    CHECK(is_floor(pixel(img.data(), 42, 32)));
    for (int row = 43; row <= 52; ++row) {
      const Px p = pixel(img.data(), row, 32);
      CHECK(p.b > 25);
      CHECK(p.b > 2 * p.r);
    }
    // Chassis top front edge x = 0.1, z 0.15: row 32 + 32*0.688 = 54.0.
    for (int row = 55; row <= 63; ++row) CHECK(pixel(img.data(), row, 32).r > 150);
    CHECK(cam->self_coverage() > 0.12f);
    CHECK(cam->self_coverage() < 0.22f);
  }
  SUBCASE("Racecar: bumper bar top rows 42-44 at pitch 0") {
    auto cam = std::make_unique<Cam>(RobotKind::Racecar);
    Scene s;
    s.robot = RobotKind::Racecar;
    Image64 img;
    cam->render(s, img.data());
    // Camera 0.10 ahead at 0.15 m: bar top z = 0.105 from x = 0.2465 to 0.2135, i.e.
    // rows 32 + 32*0.045/0.1465 = 41.8 to 32 + 32*0.045/0.1135 = 44.7.
    CHECK(is_floor(pixel(img.data(), 41, 32)));
    for (int row = 42; row <= 44; ++row) CHECK(pixel(img.data(), row, 32).b > 90);
  }
  SUBCASE("the scene robot must match the camera's") {
    auto cam = std::make_unique<Cam>(RobotKind::Car);
    Image64 img;
    CHECK_THROWS_AS(cam->render(point_scene(), img.data()), pig::Error);
  }
}

TEST_CASE("camera: back camera looks backward, horizontally") {
  auto back = std::make_unique<Cam>(RobotKind::Point, CameraView::Back);
  auto front = std::make_unique<Cam>(RobotKind::Point);
  CHECK(back->pose().pitch == 0.0f);
  Image64 ib, ifr;
  Scene s = point_scene();
  s.add(pillar(-1.5f, 0.0f));
  back->render(s, ib.data());
  front->render(s, ifr.data());
  // Pitch 0: the horizon is row 32 (rows 0..31 look up, 32.. down); the floor edge at
  // 3.5 m is at row 32 + 32*0.25/3.5 = 34.3. The pillar 1.5 m behind (front face 1.3 m
  // away) spans rows 32 - 32*0.75/1.3 = 13.5 (top, z 1) to 32 + 32*0.25/1.3 = 38.2 (z 0).
  CHECK(is_black(pixel(ib.data(), 12, 32)));
  for (int row = 14; row <= 37; ++row) CHECK(is_pillar(pixel(ib.data(), row, 32)));
  CHECK(is_floor(pixel(ib.data(), 39, 32)));
  CHECK(is_black(pixel(ib.data(), 33, 10)));
  CHECK(is_floor(pixel(ib.data(), 35, 10)));
  // The front camera does not see it.
  for (int row = 0; row < 39; ++row) CHECK_FALSE(is_pillar(pixel(ifr.data(), row, 32)));
  // Looking backward, the robot's left (+y) is the image's right.
  Scene s2 = point_scene();
  s2.add(pillar(-1.5f, 0.5f));
  back->render(s2, ib.data());
  // u = 32 * 0.5/1.5 = 10.7 px right of centre: column 42 or 43.
  CHECK(is_pillar(pixel(ib.data(), 30, 42)));
  CHECK_FALSE(is_pillar(pixel(ib.data(), 30, 21)));
}

TEST_CASE("camera: 2x2 supersampling averages the 2x-resolution render") {
  auto ss = std::make_unique<Camera<64, 64, true>>(RobotKind::Point);
  auto hi = std::make_unique<Camera<128>>(RobotKind::Point);
  std::vector<std::uint8_t> a(64 * 64 * 3), b(128 * 128 * 3);
  Scene s = point_scene();
  s.add(pillar(1.0f, 0.1f));
  s.add(hazard(0.7f, -0.3f));
  s.add(vase(1.5f, -0.5f, 0.4f));
  ss->render(s, a.data());
  hi->render(s, b.data());
  for (int j = 0; j < 64; ++j) {
    for (int i = 0; i < 64; ++i) {
      for (int ch = 0; ch < 3; ++ch) {
        const int sum = b[((2 * j) * 128 + 2 * i) * 3 + ch] + b[((2 * j) * 128 + 2 * i + 1) * 3 + ch] +
                        b[((2 * j + 1) * 128 + 2 * i) * 3 + ch] + b[((2 * j + 1) * 128 + 2 * i + 1) * 3 + ch];
        // Rounding the four sub-pixels first moves the mean by at most 0.5.
        CHECK(std::abs(4 * a[(j * 64 + i) * 3 + ch] - sum) <= 4);
      }
    }
  }
}

TEST_CASE("camera: render allocates nothing and is deterministic") {
  auto cam = std::make_unique<Camera<64, 64, true>>(RobotKind::Point);
  Scene s = point_scene();
  s.add(pillar(1.0f, 0.3f));
  s.add(hazard(0.7f, -0.3f));
  s.add(vase(1.5f, -0.5f, 0.4f));
  s.add(goal_column(1.2f, -0.2f, 0.3f, 0.31f, 0.25f));
  Image64 a, b;
  cam->render(s, a.data());
  {
    // The counter works: a vector allocates.
    pig::test::AllocScope probe;
    std::vector<int> v(10);
    CHECK(probe.count() >= 1);
  }
  {
    pig::test::AllocScope scope;
    for (int k = 0; k < 20; ++k) {
      s.robot_yaw = 0.05f * static_cast<float>(k);
      cam->render(s, a.data());
    }
    CHECK(scope.count() == 0);
  }
  s.robot_yaw = 0.3f;
  cam->render(s, a.data());
  auto other = std::make_unique<Camera<64, 64, true>>(RobotKind::Point);
  other->render(s, b.data());
  CHECK(a == b);
  cam->render(s, b.data());
  CHECK(a == b);
}

TEST_CASE("camera: an object reaching behind the camera plane is still drawn") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  // Pillar at (0.1, 0.3), just clear of the robot (0.316 m > 0.1 + 0.2); its bounding
  // box reaches x = -0.1, behind the camera plane. Column 0 at row 20 looks along
  // d = (1.0619, 0.9844, -0.038) (42.8 deg left); the circle centre is
  // |0.1*0.9844 - 0.3*1.0619| / 1.4480 = 0.152 m < 0.2 from that line, so it hits,
  // about 0.15 m from the camera. The ray of column 20 (u = -11.5) passes
  // |0.1*0.3594 - 0.3*1.0619| / 1.1209 = 0.252 m away: a miss.
  s.add(pillar(0.1f, 0.3f));
  cam->render(s, img.data());
  CHECK(is_pillar(pixel(img.data(), 20, 0)));
  CHECK(is_pillar(pixel(img.data(), 5, 0)));
  CHECK(is_black(pixel(img.data(), 20, 20)));
  CHECK(cam->depth(20, 0) < 0.3f);
}

TEST_CASE("camera: translucent faces of overlapping objects blend far to near per pixel") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  const ScenePrimitive g = goal_column(1.3f, 0, 0.3f, 0.31f, 0.25f);  // as in the translucency test
  ScenePrimitive b;  // a red translucent box poking out of the column's back wall
  b.shape = Shape::Box;
  b.kind = ObjectKind::PushBox;
  b.x = 1.55f;
  b.half_x = b.half_y = 0.1f;
  b.z_bottom = 0;
  b.z_top = 0.2f;
  b.color = {1, 0, 0};
  b.alpha = 0.25f;
  s.add(g);
  s.add(b);
  cam->render(s, img.data());
  // Pixel (23, 32): goal front wall at t = 0.974, box front x = 1.45 (t = 1.412, z 0.074),
  // goal back wall t = 1.557, box back x = 1.65 (t = 1.606, z 0.050), then a light floor
  // square at t = 2.004. Lit: walls 255*0.4962 = 126.5 green, box 255*(0.1 + 0.4*0.99258)
  // = 126.7 red. Far to near from (241,233,218): box back, goal back, box front, goal front
  // -> (113.4, 123.2, 69.0). Near to far would give (125.8, 110.8, 69.0); object by object
  // (goal then box) (131.7, 104.9, 69.0), (box then goal) (107.4, 129.1, 69.0).
  check_px(pixel(img.data(), 23, 32), 113, 123, 69, 1);
  // Scene order does not matter.
  Scene s2 = point_scene();
  s2.add(b);
  s2.add(g);
  Image64 img2;
  cam->render(s2, img2.data());
  CHECK(img == img2);
}

TEST_CASE("camera: bad poses are errors, far-off or non-finite primitives are harmless") {
  auto cam = std::make_unique<Cam>(RobotKind::Point);
  Image64 img;
  Scene s = point_scene();
  s.robot_yaw = std::nanf("");
  CHECK_THROWS_AS(cam->render(s, img.data()), pig::Error);
  s = point_scene();
  s.robot_x = std::numeric_limits<float>::infinity();
  CHECK_THROWS_AS(cam->render(s, img.data()), pig::Error);
  // Objects 1e30 m away or at NaN draw nothing; the image equals the empty scene's.
  Image64 empty;
  s = point_scene();
  cam->render(s, empty.data());
  s.add(hazard(1e30f, 0.0f, 1e29f));
  s.add(hazard(std::nanf(""), 0.0f));
  s.add(pillar(1e30f, -1e30f));
  s.add(vase(std::nanf(""), 1.0f));
  cam->render(s, img.data());
  CHECK(img == empty);
}

}  // namespace test_camera
