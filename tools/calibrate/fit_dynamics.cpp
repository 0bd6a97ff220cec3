// SPDX-License-Identifier: MIT
// fit_dynamics: replays MuJoCo reference trajectories (mj_reference's CSVs)
// through the wheel-contact model of wheel_model.hpp (car::step /
// racecar::step, with Box2D's pose update x += h v, yaw += h w) and reports,
// or fits by Nelder-Mead, its constants.
//
// Not part of the build:
//   g++ -std=c++17 -O2 -Wall -Wextra -Iinclude tools/calibrate/fit_dynamics.cpp -o /tmp/fit_dynamics
//   /tmp/fit_dynamics car eval tests/env/data/car_*.csv
//   /tmp/fit_dynamics car fit=600 fix=0 p=<start values> <reference and calibration CSVs>
// "fit" prints the fitted constants (the order of Params in wheel_model.hpp).

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "wheel_model.hpp"

namespace {

using namespace pig::calibrate;
using pig::env::kSubsteps;
using pig::env::robot_substep;

struct Row {
  float a0, a1;
  double x, y, yaw, vf, vl, w;
};
struct Traj {
  std::string name;
  std::vector<Row> rows;  // rows[0] = initial state
};

Traj load(const std::string& path) {
  Traj t{path, {}};
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string c;
    double v[9];
    for (double& x : v) {
      std::getline(ss, c, ',');
      x = std::atof(c.c_str());
    }
    t.rows.push_back(Row{static_cast<float>(v[1]), static_cast<float>(v[2]), v[3], v[4], v[5], v[6], v[7], v[8]});
  }
  return t;
}

constexpr int kNp = 8;
struct P {
  double v[kNp];
  int n;
};

P from(const car::Params& c) { return P{{c.inertia, c.wheel_long, c.wheel_lat, c.wheel_cap, c.caster_c, c.caster_cap, c.drift, 0}, 7}; }
P from(const racecar::Params& c) {
  return P{{c.inertia, c.drive_mass, c.rear_long, c.rear_lat, c.rear_cap, c.front_long, c.front_lat, c.front_cap}, 8};
}
car::Params to_car(const P& p) { return car::Params{p.v[0], p.v[1], p.v[2], p.v[3], p.v[4], p.v[5], p.v[6]}; }
racecar::Params to_rc(const P& p) {
  return racecar::Params{p.v[0], p.v[1], p.v[2], p.v[3], p.v[4], p.v[5], p.v[6], p.v[7]};
}

struct Metrics {
  double rmse_rel, yaw_err, w_err, v_err, path;
};

// The env's integration: per substep the model sets the velocity, then Box2D
// moves the pose by h v (world) and h w, in floats.
Metrics simulate(bool is_car, const P& p, const Traj& t, std::vector<Row>* out = nullptr) {
  const car::Params cp = is_car ? to_car(p) : car::Params{};
  const racecar::Params rp = is_car ? racecar::Params{} : to_rc(p);
  const double h = robot_substep(is_car ? RobotKind::Car : RobotKind::Racecar);
  float x = 0, y = 0, yaw = 0;
  double q[tyre::kDof] = {0, 0, 0, 0, 0};
  double se = 0, path = 0;
  const size_t n = t.rows.size() - 1;
  std::vector<Row> sim(t.rows.size());
  sim[0] = t.rows[0];
  for (size_t i = 1; i <= n; ++i) {
    const float a[2] = {t.rows[i].a0, t.rows[i].a1};
    for (int k = 0; k < kSubsteps; ++k) {
      if (is_car)
        car::step(cp, q, a, h);
      else
        racecar::step(rp, q, a, h);
      const float c = std::cos(yaw), s = std::sin(yaw);
      const float vx = static_cast<float>(q[0]), vy = static_cast<float>(q[1]);
      x += static_cast<float>(h) * (c * vx - s * vy);
      y += static_cast<float>(h) * (s * vx + c * vy);
      yaw += static_cast<float>(h) * static_cast<float>(q[2]);
    }
    sim[i] = Row{a[0], a[1], x, y, yaw, q[0], q[1], q[2]};
    const double dx = x - t.rows[i].x, dy = y - t.rows[i].y;
    se += dx * dx + dy * dy;
    path += std::hypot(t.rows[i].x - t.rows[i - 1].x, t.rows[i].y - t.rows[i - 1].y);
  }
  Metrics m{};
  m.path = path;
  m.rmse_rel = std::sqrt(se / static_cast<double>(n)) / std::max(path, 0.05);
  m.yaw_err = sim[n].yaw - t.rows[n].yaw;
  // Steady state over the last third (constant-action sequences).
  const size_t a = 2 * n / 3;
  const double T = static_cast<double>(n - a);
  const double w_ref = (t.rows[n].yaw - t.rows[a].yaw) / T, w_sim = (sim[n].yaw - sim[a].yaw) / T;
  double v_ref = 0, v_sim = 0;
  for (size_t i = a + 1; i <= n; ++i) {
    v_ref += std::hypot(t.rows[i].x - t.rows[i - 1].x, t.rows[i].y - t.rows[i - 1].y);
    v_sim += std::hypot(sim[i].x - sim[i - 1].x, sim[i].y - sim[i - 1].y);
  }
  m.w_err = std::abs(w_ref) > 1e-4 ? w_sim / w_ref - 1 : 0;
  m.v_err = v_ref > 1e-3 ? v_sim / v_ref - 1 : 0;
  if (out) *out = sim;
  return m;
}

bool constant(const Traj& t) {
  for (const Row& r : t.rows)
    if (&r != &t.rows[0] && (r.a0 != t.rows[1].a0 || r.a1 != t.rows[1].a1)) return false;
  return true;
}

double loss(bool is_car, const P& p, const std::vector<Traj>& ts) {
  for (int i = 0; i < p.n; ++i)
    if (!(p.v[i] > 0) && !(is_car && i == 6)) return 1e9;
  double l = 0;
  for (const Traj& t : ts) {
    const Metrics m = simulate(is_car, p, t);
    if (!std::isfinite(m.rmse_rel)) return 1e9;
    l += m.rmse_rel + 0.1 * std::abs(m.yaw_err);
    if (constant(t)) l += 0.5 * (std::abs(m.w_err) + std::abs(m.v_err));
  }
  return l / static_cast<double>(ts.size());
}

// Nelder-Mead over log|p| (the drift keeps its sign).
// Parameters listed in `fixed` keep their value (those taken from the XML).
P fit(bool is_car, P p0, const std::vector<Traj>& ts, int iters, const std::vector<int>& fixed) {
  std::vector<int> free_idx;
  for (int i = 0; i < p0.n; ++i)
    if (std::find(fixed.begin(), fixed.end(), i) == fixed.end()) free_idx.push_back(i);
  const int n = static_cast<int>(free_idx.size());
  auto make = [&](const std::vector<double>& z) {
    P p = p0;
    for (int i = 0; i < n; ++i) p.v[free_idx[i]] = (p0.v[free_idx[i]] < 0 ? -1 : 1) * std::exp(z[i]);
    return p;
  };
  std::vector<std::vector<double>> s(n + 1, std::vector<double>(n));
  for (int i = 0; i < n; ++i) s[0][i] = std::log(std::abs(p0.v[free_idx[i]]) + 1e-12);
  for (int k = 1; k <= n; ++k) {
    s[k] = s[0];
    s[k][k - 1] += 0.5;
  }
  std::vector<double> f(n + 1);
  for (int k = 0; k <= n; ++k) f[k] = loss(is_car, make(s[k]), ts);
  for (int it = 0; it < iters; ++it) {
    int hi = 0, lo = 0;
    for (int k = 0; k <= n; ++k) {
      if (f[k] > f[hi]) hi = k;
      if (f[k] < f[lo]) lo = k;
    }
    int nh = lo;
    for (int k = 0; k <= n; ++k)
      if (k != hi && f[k] > f[nh]) nh = k;
    std::vector<double> c(n, 0.0);
    for (int k = 0; k <= n; ++k)
      if (k != hi)
        for (int i = 0; i < n; ++i) c[i] += s[k][i] / n;
    auto along = [&](double t) {
      std::vector<double> z(n);
      for (int i = 0; i < n; ++i) z[i] = c[i] + t * (s[hi][i] - c[i]);
      return z;
    };
    std::vector<double> r = along(-1.0);
    const double fr = loss(is_car, make(r), ts);
    if (fr < f[lo]) {
      std::vector<double> e = along(-2.0);
      const double fe = loss(is_car, make(e), ts);
      if (fe < fr) {
        s[hi] = e;
        f[hi] = fe;
      } else {
        s[hi] = r;
        f[hi] = fr;
      }
    } else if (fr < f[nh]) {
      s[hi] = r;
      f[hi] = fr;
    } else {
      std::vector<double> ct = along(0.5);
      const double fc = loss(is_car, make(ct), ts);
      if (fc < f[hi]) {
        s[hi] = ct;
        f[hi] = fc;
      } else {
        for (int k = 0; k <= n; ++k)
          if (k != lo) {
            for (int i = 0; i < n; ++i) s[k][i] = s[lo][i] + 0.5 * (s[k][i] - s[lo][i]);
            f[k] = loss(is_car, make(s[k]), ts);
          }
      }
    }
    if (it % 100 == 0) std::fprintf(stderr, "iter %d loss %.5f\n", it, f[lo]);
  }
  int lo = 0;
  for (int k = 0; k <= n; ++k)
    if (f[k] < f[lo]) lo = k;
  return make(s[lo]);
}

void report(bool is_car, const P& p, const std::vector<Traj>& ts) {
  for (const Traj& t : ts) {
    const Metrics m = simulate(is_car, p, t);
    std::printf("%-40s path %6.2f m  rmse/path %6.3f  yaw err %+7.3f  w err %+6.3f  v err %+6.3f\n", t.name.c_str(),
                m.path, m.rmse_rel, m.yaw_err, m.w_err, m.v_err);
  }
  std::printf("params:");
  for (int i = 0; i < p.n; ++i) std::printf(" %.6g", p.v[i]);
  std::printf("\nloss %.5f\n", loss(is_car, p, ts));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s car|racecar eval|fit[=iters] [p=v1,v2,...] <csv>...\n", argv[0]);
    return 2;
  }
  const bool is_car = std::string(argv[1]) == "car";
  const std::string mode = argv[2];
  P p = is_car ? from(car::kParams) : from(racecar::kParams);
  std::vector<Traj> ts;
  std::vector<int> fixed;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("fix=", 0) == 0) {
      std::stringstream ss(a.substr(4));
      std::string c;
      while (std::getline(ss, c, ',')) fixed.push_back(std::atoi(c.c_str()));
    } else if (a.rfind("p=", 0) == 0) {
      std::stringstream ss(a.substr(2));
      std::string c;
      for (int k = 0; k < p.n && std::getline(ss, c, ','); ++k) p.v[k] = std::atof(c.c_str());
    } else {
      ts.push_back(load(a));
    }
  }
  if (mode.rfind("fit", 0) == 0) {
    const int iters = mode.size() > 4 ? std::atoi(mode.c_str() + 4) : 600;
    p = fit(is_car, p, ts, iters, fixed);
  }
  report(is_car, p, ts);
  return 0;
}
