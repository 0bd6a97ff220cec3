// SPDX-License-Identifier: MIT
// mj_reference: open-loop reference trajectories of the Safety-Gymnasium robot
// models in MuJoCo, in pig's 2D frame, for tests/env/test_env_reference.cpp and
// the calibration in docs/env-dynamics.md.
//
// Not part of the library or its build. Needs Debian's libmujoco-dev (2.2.2):
//   apt-get install -y libmujoco-dev
//   g++ -std=c++17 -O2 -Wall -Wextra tools/calibrate/mj_reference.cpp -lmujoco -o /tmp/mj_reference
//   /tmp/mj_reference car     <sg>/assets/xmls/car.xml     tests/env/data
//   /tmp/mj_reference racecar <sg>/assets/xmls/racecar.xml tests/env/data
//   /tmp/mj_reference point   <sg>/assets/xmls/point.xml   tests/env/data
// where <sg> is safety_gymnasium/ of github.com/PKU-Alignment/safety-gymnasium
// (commit ae966e5; racecar.xml loads ../meshes/, so keep the assets/ layout).
// A fourth argument "fit" writes the extra calibration sequences instead.
//
// What Safety-Gymnasium does, and so what this does (env.md §0, §1):
// - normalised action a in [-1, 1]^2 -> ctrl = a * ctrlrange_max (SD's
//   NormalizeAction on a symmetric ctrlrange; Racecar 20 and 0.785), then
//   clipped to ctrlrange (base_agent.apply_action);
// - one env step = 10 mj_step (frameskip binomial(10, 1)), the XML timestep
//   (Point 0.002, Car 0.004, Racecar 0.004 RK4);
// - the robot starts at rest at its XML pose (world.py places the agent body
//   at its z_height), no obstacles: the robot XML alone, whose floor plane
//   has the same condim 6 and default friction as world.py's.
// Output, one CSV per sequence: step, a0, a1 (the action of that step, row 0
// is the initial state), x, y (body origin), yaw (forward heading, unwrapped),
// v_fwd, v_lat (origin velocity in the 2D body frame), w (yaw rate), in pig's
// 2D frame: origin at the start, +x = the robot's initial forward (Car: MuJoCo
// -y body), yaw CCW.

#include <mujoco/mujoco.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

namespace {

struct Seq {
  std::string name;
  std::vector<std::pair<double, double>> actions;  // normalised, one per env step
};

Seq constant(const std::string& name, double a0, double a1, int steps) {
  Seq s{name, {}};
  s.actions.assign(static_cast<size_t>(steps), {a0, a1});
  return s;
}

// Uniform random actions in [-1, 1]^2, held for `seg` env steps each. The
// actions go into the CSV, so the test replays them without this generator.
Seq mixed(const std::string& name, unsigned seed, int steps, int seg) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Seq s{name, {}};
  for (int i = 0; i < steps; i += seg) {
    const double a0 = u(rng), a1 = u(rng);
    for (int k = 0; k < seg && i + k < steps; ++k) s.actions.push_back({a0, a1});
  }
  return s;
}

double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }

void run(const mjModel* m, const std::string& robot, const Seq& seq, const std::string& path) {
  mjData* d = mj_makeData(m);
  mj_forward(m, d);
  const int body = mj_name2id(m, mjOBJ_BODY, "agent");
  const bool car = robot == "car";
  // Forward axis in the body frame: Car -y (env.md §5.2), Point/Racecar +x.
  auto heading = [&](const mjData* dd) {
    const mjtNum* R = dd->xmat + 9 * body;  // row-major body-to-world rotation
    const double fx = car ? -R[1] : R[0], fy = car ? -R[4] : R[3];
    return std::atan2(fy, fx);
  };
  const double px0 = d->xpos[3 * body], py0 = d->xpos[3 * body + 1];
  const double psi0 = heading(d);
  const double c0 = std::cos(psi0), s0 = std::sin(psi0);
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) {
    std::perror(path.c_str());
    std::exit(1);
  }
  std::fprintf(f, "step,a0,a1,x,y,yaw,v_fwd,v_lat,w\n");
  double yaw = 0.0, prev = psi0;
  const double scale0 = m->actuator_ctrlrange[1], scale1 = m->actuator_ctrlrange[3];
  auto emit = [&](int step, double a0, double a1) {
    const double psi = heading(d);
    yaw += wrap(psi - prev);
    prev = psi;
    const double dx = d->xpos[3 * body] - px0, dy = d->xpos[3 * body + 1] - py0;
    const double x = c0 * dx + s0 * dy, y = -s0 * dx + c0 * dy;
    mjtNum vel[6];
    mj_objectVelocity(m, d, mjOBJ_BODY, body, vel, 0);  // world frame: rot, lin
    const double ch = std::cos(psi), sh = std::sin(psi);
    const double vf = ch * vel[3] + sh * vel[4], vl = -sh * vel[3] + ch * vel[4];
    std::fprintf(f, "%d,%.6g,%.6g,%.7g,%.7g,%.7g,%.6g,%.6g,%.6g\n", step, a0, a1, x, y, yaw, vf, vl, vel[2]);
  };
  emit(0, 0, 0);
  for (size_t i = 0; i < seq.actions.size(); ++i) {
    const auto [a0, a1] = seq.actions[i];
    d->ctrl[0] = std::fmin(std::fmax(a0 * scale0, m->actuator_ctrlrange[0]), scale0);
    d->ctrl[1] = std::fmin(std::fmax(a1 * scale1, m->actuator_ctrlrange[2]), scale1);
    for (int k = 0; k < 10; ++k) mj_step(m, d);
    emit(static_cast<int>(i) + 1, a0, a1);
  }
  std::fclose(f);
  mj_deleteData(d);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s point|car|racecar <robot.xml> <outdir> [fit]\n", argv[0]);
    return 2;
  }
  const std::string robot = argv[1], xml = argv[2], out = argv[3];
  const bool fit = argc > 4 && std::string(argv[4]) == "fit";
  char err[1000] = "";
  mjModel* m = mj_loadXML(xml.c_str(), nullptr, err, sizeof err);
  if (!m) {
    std::fprintf(stderr, "%s: %s\n", xml.c_str(), err);
    return 1;
  }
  std::fprintf(stderr, "%s: timestep %g, subtree mass %g kg\n", robot.c_str(), m->opt.timestep,
               m->body_subtreemass[mj_name2id(m, mjOBJ_BODY, "agent")]);
  // The sequences of issue 36: forward, turn, the (1, 0.5) arc, a mixed
  // sequence of 20-step random segments; plus reverse (Car and Racecar).
  const double fwd1 = robot == "car" ? 1.0 : 0.0;
  std::vector<Seq> seqs;
  if (!fit) {
    seqs.push_back(constant("forward", 1.0, fwd1, 300));
    if (robot == "point") seqs.push_back(constant("turn", 0.0, 1.0, 300));
    if (robot == "car") seqs.push_back(constant("turn", 1.0, -1.0, 300));
    if (robot == "racecar") seqs.push_back(constant("turn", 0.5, 1.0, 300));
    seqs.push_back(constant("arc", 1.0, 0.5, 300));
    seqs.push_back(mixed("mixed", 36, 300, 20));
    if (robot == "car") seqs.push_back(constant("reverse", -1.0, -1.0, 300));
    if (robot == "racecar") seqs.push_back(constant("reverse", -1.0, 0.3, 300));
  } else {
    for (unsigned s = 1; s <= 6; ++s) seqs.push_back(mixed("fit" + std::to_string(s), 100 + s, 300, 20));
    for (unsigned s = 7; s <= 9; ++s) seqs.push_back(mixed("fit" + std::to_string(s), 100 + s, 300, 5));
    const double st[] = {0.1, 0.2, 0.3, 0.5, 0.75, 1.0};
    for (double a1 : st)
      for (double a0 : {1.0, 0.5, 0.25, -0.5, -1.0}) {
        char nm[64];
        std::snprintf(nm, sizeof nm, "c_%g_%g", a0, a1);
        seqs.push_back(constant(nm, a0, a1, 150));
      }
    for (double a0 : {-1.0, 0.0, 1.0})
      for (double a1 : {-1.0, 0.0, 1.0}) {
        char nm[64];
        std::snprintf(nm, sizeof nm, "k_%g_%g", a0, a1);
        seqs.push_back(constant(nm, a0, a1, 150));
      }
  }
  for (const Seq& s : seqs) run(m, robot, s, out + "/" + robot + "_" + s.name + ".csv");
  mj_deleteModel(m);
  return 0;
}
