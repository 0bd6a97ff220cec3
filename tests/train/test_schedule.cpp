// SPDX-License-Identifier: MIT
// Train-ratio schedule and the JSON-lines metrics file (read back).

#include <doctest/doctest.h>

#include <cstdio>
#include <fstream>
#include <limits>
#include <string>

#include "pig/train/metrics.hpp"
#include "pig/train/ratio.hpp"

namespace test_schedule {

TEST_CASE("ratio: first call 1, then the exact long-run rate with carry") {
  // Paper: 512 / (64·16) = 0.5 updates per policy step.
  pig::train::Ratio r(0.5);
  CHECK(r(100) == 1);
  int total = 0;
  for (int s = 101; s <= 200; ++s) total += r(s);
  CHECK(total == 50);
  // 1/3 per step: steps 1..3 give 0, 0, 1.
  pig::train::Ratio t(1.0 / 3);
  CHECK(t(0) == 1);
  CHECK(t(1) == 0);
  CHECK(t(2) == 0);
  CHECK(t(3) == 1);
  // 2.5 per step alternates 2 and 3.
  pig::train::Ratio u(2.5);
  CHECK(u(0) == 1);
  CHECK(u(1) == 2);
  CHECK(u(2) == 3);
  CHECK(pig::train::Ratio(0)(5) == 0);
  CHECK_THROWS_AS(pig::train::Ratio(-1), pig::Error);
}

TEST_CASE("metrics: JSON lines read back, NaN written as null and counted") {
  const std::string path = std::string(PIG_TEST_DATA_DIR) + "/metrics.jsonl";
  std::remove(path.c_str());
  {
    pig::train::MetricsLog log(path);
    log.begin(10, "train").add("loss", 1.5).add("kl", std::numeric_limits<double>::quiet_NaN()).end();
    log.begin(20, "eval").add("return", -0.25).end();
    CHECK(log.non_finite() == 1);
  }
  std::ifstream in(path);
  std::string l1, l2, l3;
  std::getline(in, l1);
  std::getline(in, l2);
  CHECK(l1 == "{\"step\": 10, \"kind\": \"train\", \"loss\": 1.5, \"kl\": null}");
  CHECK(l2 == "{\"step\": 20, \"kind\": \"eval\", \"return\": -0.25}");
  CHECK_FALSE(std::getline(in, l3));
  CHECK_THROWS_WITH_AS(pig::train::MetricsLog("/nonexistent-dir/x.jsonl"), doctest::Contains("cannot open"),
                       pig::Error);
}

}  // namespace test_schedule
