// SPDX-License-Identifier: MIT
// topdown.hpp: where things land in the bird's-eye view.

#include <doctest/doctest.h>

#include <cstdint>
#include <vector>

#include "alloc_counter.hpp"
#include "pig/env/topdown.hpp"

namespace test_topdown {

using namespace pig::env;

namespace {
struct Px {
  int r, g, b;
};
Px at(const std::vector<std::uint8_t>& img, int w, int col, int row) {
  const std::uint8_t* p = &img[(static_cast<std::size_t>(row) * w + col) * 3];
  return {p[0], p[1], p[2]};
}
}  // namespace

TEST_CASE("topdown: floor, hazard, pillar and robot at their pixels") {
  // 200 x 200 px over [-2.5, 2.5]^2: 40 px per metre; world (x, y) is at column
  // 100 + 40x - 0.5, row 100 - 40y - 0.5.
  TopDown td(200, 200, 2.5f);
  CHECK(td.scale() == doctest::Approx(40.0));
  Scene s;
  s.robot = RobotKind::Point;
  s.robot_x = -1.0f;
  s.robot_y = 1.0f;
  s.robot_yaw = 0;
  ScenePrimitive hz;
  hz.shape = Shape::FloorDisc;
  hz.kind = ObjectKind::Hazard;
  hz.x = 1.0f;
  hz.y = -1.0f;
  hz.radius = 0.2f;
  hz.color = {0, 0, 1};
  hz.alpha = 0.25f;
  s.add(hz);
  ScenePrimitive pl;
  pl.shape = Shape::Cylinder;
  pl.kind = ObjectKind::Pillar;
  pl.x = 1.0f;
  pl.y = 1.0f;
  pl.radius = 0.2f;
  pl.z_top = 1;
  pl.color = {0.5f, 0.5f, 1};
  s.add(pl);
  std::vector<std::uint8_t> img(td.image_bytes());
  {
    pig::test::AllocScope scope;
    td.render(s, img.data());
    CHECK(scope.count() == 0);
  }
  // Hazard centre (1, -1) -> column 139.5, row 139.5; pixel (139, 139) centre is (0.9875, -0.9875),
  // in floor square (2, -3): odd, dark (219,214,195) -> 0.5625*dark + (0,0,111.6).
  const Px h = at(img, 200, 139, 139);
  CHECK(h.r == 123);
  CHECK(h.g == 120);
  CHECK(h.b == 221);
  // Pillar centre (1, 1) -> column 139, row 59: base colour (128,128,255).
  const Px p = at(img, 200, 139, 59);
  CHECK(p.r == 128);
  CHECK(p.b == 255);
  // Robot at (-1, 1): its red sphere shows 0.06 m behind the centre (column 57, row 59),
  // the blue arrow 0.1 m ahead is under the white heading line (column 64, row 59), and
  // 0.12 m ahead, half a line width off axis, the arrow is blue (column 64, row 61 is y = 0.9625).
  const Px body = at(img, 200, 57, 59);
  CHECK(body.r > 150);
  CHECK(body.g < 30);
  const Px line = at(img, 200, 64, 59);
  CHECK(line.r == 255);
  CHECK(line.g == 255);
  const Px arrow = at(img, 200, 64, 61);
  CHECK(arrow.b > 90);
  CHECK(arrow.r < 10);
  // Far corner: floor (square parity at (2.4875, -2.4875): 7 + -8 = -1, odd -> dark).
  const Px fl = at(img, 200, 199, 199);
  CHECK(fl.r == 219);
}

}  // namespace test_topdown
