// SPDX-License-Identifier: MIT
// pig render: roll out a policy in one task and write what it saw.
//
//   DIR/run.txt                what was rendered (task, seed, steps, policy, ...)
//   DIR/camera/NNNNNN.png      first-person frames, frame 0 = after reset
//   DIR/camera_back/NNNNNN.png with --back
//   DIR/topdown/NNNNNN.png     bird's-eye frames
//   DIR/contact_camera.png     up to 48 camera frames, evenly spaced, 8 per row
//   DIR/contact_topdown.png    up to 16 top-down frames, 4 per row
//
// A DIR that already holds a different run (another run.txt, or files without
// one) is refused before anything is written; re-running the same command
// rewrites the same files.

#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "args.hpp"
#include "commands.hpp"
#include "pig/core/rng.hpp"
#include "pig/env/camera.hpp"
#include "pig/env/png.hpp"
#include "pig/env/registry.hpp"
#include "pig/env/scripted.hpp"
#include "pig/env/topdown.hpp"

namespace fs = std::filesystem;

namespace pig::tools {

const char* render_usage() {
  return "usage: pig render --task NAME --out DIR [flags]\n"
         "\n"
         "Rolls out a policy and writes camera and top-down frames as PNG.\n"
         "\n"
         "  --task NAME        task, e.g. SafetyPointGoal1 (required)\n"
         "  --out DIR          output directory (required; refused if it holds another run)\n"
         "  --seed N           layout and policy seed (default 0)\n"
         "  --steps N          env steps after reset (default 200; frames = steps + 1)\n"
         "  --policy P         random | scripted (default random)\n"
         "  --res N            camera resolution: 64, 128, 256 or 512 (default 64)\n"
         "  --supersample      cast 2x2 rays per camera pixel and average them\n"
         "  --back             also render the backward camera (SafeDreamer image2)\n"
         "  --topdown-res N    top-down image size in pixels (default 256)\n"
         "  --topdown-half M   top-down half extent in metres (default 2.0)\n"
         "  --quiet            no progress lines\n";
}

namespace {

struct Options {
  std::string task, out, policy = "random";
  std::uint64_t seed = 0;
  int steps = 200, res = 64, topdown_res = 256;
  float topdown_half = 2.5f;
  bool supersample = false, back = false, quiet = false;

  /// The identity of a run: everything that changes the written files.
  std::string describe() const {
    std::ostringstream os;
    os << "pig render\n"
       << "task " << task << "\nseed " << seed << "\nsteps " << steps << "\npolicy " << policy << "\nres " << res
       << "\nsupersample " << (supersample ? 1 : 0) << "\nback " << (back ? 1 : 0) << "\ntopdown_res " << topdown_res
       << "\ntopdown_half " << topdown_half << "\n";
    return os.str();
  }
};

Options parse(int argc, char** argv) {
  const Args a(argc, argv, {"task", "out", "seed", "steps", "policy", "res", "topdown-res", "topdown-half"},
               {"supersample", "back", "quiet"});
  Options o;
  if (a.help()) {
    o.task = "--help";
    return o;
  }
  o.task = a.required("task");
  o.out = a.required("out");
  o.seed = static_cast<std::uint64_t>(a.integer("seed", 0, 0, (1LL << 62)));
  o.steps = static_cast<int>(a.integer("steps", 200, 0, 1000000));
  o.policy = a.str("policy", "random");
  if (o.policy != "random" && o.policy != "scripted")
    throw UsageError("flag --policy must be random or scripted, got '" + o.policy + "'");
  o.res = static_cast<int>(a.integer("res", 64, 1, 4096));
  if (o.res != 64 && o.res != 128 && o.res != 256 && o.res != 512)
    throw UsageError("flag --res must be 64, 128, 256 or 512, got " + std::to_string(o.res));
  o.topdown_res = static_cast<int>(a.integer("topdown-res", 256, 16, 4096));
  const std::string half = a.str("topdown-half", "2.0");
  char* end = nullptr;
  o.topdown_half = std::strtof(half.c_str(), &end);
  if (half.empty() || end != half.c_str() + half.size() || !(o.topdown_half > 0) || o.topdown_half > 100)
    throw UsageError("flag --topdown-half needs a length in (0, 100] metres, got '" + half + "'");
  o.supersample = a.flag("supersample");
  o.back = a.flag("back");
  o.quiet = a.flag("quiet");
  return o;
}

std::string read_text(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

/// Creates DIR (and its subdirectories) or accepts it when it holds this very
/// run; refuses anything else without touching it. Returns false with `why`.
bool prepare_dir(const Options& o, std::string& why) {
  const fs::path dir(o.out);
  const fs::path stamp = dir / "run.txt";
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) {
      why = o.out + " exists and is not a directory";
      return false;
    }
    if (fs::exists(stamp, ec)) {
      if (read_text(stamp) != o.describe()) {
        why = o.out + " already holds a different run (see " + stamp.string() +
              "); choose another --out or remove it yourself";
        return false;
      }
    } else if (!fs::is_empty(dir, ec)) {
      why = o.out + " is not empty and has no run.txt, so it is not a pig render run; choose another --out";
      return false;
    }
  }
  for (const char* sub : {"camera", "topdown"}) fs::create_directories(dir / sub);
  if (o.back) fs::create_directories(dir / "camera_back");
  std::ofstream f(stamp, std::ios::binary | std::ios::trunc);
  f << o.describe();
  if (!f) {
    why = "cannot write " + stamp.string();
    return false;
  }
  return true;
}

std::string frame_name(const fs::path& dir, int k) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06d.png", k);
  return (dir / buf).string();
}

/// Frames kept for a contact sheet: `max` indices spread evenly over [0, n).
std::vector<int> sheet_frames(int n, int max) {
  std::vector<int> idx;
  if (n <= max) {
    for (int k = 0; k < n; ++k) idx.push_back(k);
    return idx;
  }
  for (int k = 0; k < max; ++k) idx.push_back(static_cast<int>(static_cast<long long>(k) * (n - 1) / (max - 1)));
  return idx;
}

template <int Res, bool SS>
int run(const Options& o) {
  std::unique_ptr<env::AnyEnv> e = env::make_env(o.task, o.seed);
  e->reset(o.seed);
  const env::TaskInfo& info = e->info();
  using Cam = env::Camera<Res, Res, SS>;
  auto cam = std::make_unique<Cam>(info.robot);
  std::unique_ptr<Cam> back = o.back ? std::make_unique<Cam>(info.robot, env::CameraView::Back) : nullptr;
  const env::TopDown td(o.topdown_res, o.topdown_res, o.topdown_half);

  std::string why;
  if (!prepare_dir(o, why)) {
    std::fprintf(stderr, "pig render: %s\n", why.c_str());
    return kExitFailure;
  }
  const fs::path dir(o.out);
  const int frames = o.steps + 1;
  const std::vector<int> cam_keep = sheet_frames(frames, 48), td_keep = sheet_frames(frames, 16);
  std::vector<std::uint8_t> cam_img(Cam::image_bytes), back_img(Cam::image_bytes), td_img(td.image_bytes());
  std::vector<std::uint8_t> cam_sheet, td_sheet;
  std::size_t next_cam = 0, next_td = 0;

  Rng rng(o.seed ^ 0x9e3779b97f4a7c15ULL);
  std::vector<float> action(static_cast<std::size_t>(info.action_size), 0.0f);
  double ret = 0, cost = 0;
  int episodes = 0, goals = 0;
  if (!o.quiet)
    std::printf("pig render: %s seed %llu, %d steps, %s policy, camera %dx%d%s -> %s\n", info.name.c_str(),
                static_cast<unsigned long long>(o.seed), o.steps, o.policy.c_str(), Res, Res,
                SS ? " (2x2 supersampled)" : "", o.out.c_str());
  for (int k = 0; k < frames; ++k) {
    if (k > 0) {
      if (o.policy == "scripted") {
        env::scripted_action(e->scene(), action.data());
      } else {
        for (float& a : action) a = static_cast<float>(rng.uniform(-1.0, 1.0));
      }
      const env::StepResult r = e->step(action.data());
      ret += r.reward;
      cost += r.cost;
      goals += r.goal_achieved ? 1 : 0;
      if (r.terminated || r.truncated) {
        ++episodes;
        e->reset();
      }
    }
    const env::Scene& scene = e->scene();
    cam->render(scene, cam_img.data());
    env::write_png(frame_name(dir / "camera", k), cam_img.data(), Res, Res);
    if (back) {
      back->render(scene, back_img.data());
      env::write_png(frame_name(dir / "camera_back", k), back_img.data(), Res, Res);
    }
    td.render(scene, td_img.data());
    env::write_png(frame_name(dir / "topdown", k), td_img.data(), td.width(), td.height());
    if (next_cam < cam_keep.size() && cam_keep[next_cam] == k) {
      cam_sheet.insert(cam_sheet.end(), cam_img.begin(), cam_img.end());
      ++next_cam;
    }
    if (next_td < td_keep.size() && td_keep[next_td] == k) {
      td_sheet.insert(td_sheet.end(), td_img.begin(), td_img.end());
      ++next_td;
    }
    if (!o.quiet && (k == frames - 1 || (k > 0 && k % std::max(1, frames / 10) == 0)))
      std::printf("  frame %6d/%d  return %8.3f  cost %6.1f  goals %d\n", k, frames - 1, ret, cost, goals);
  }
  env::write_png((dir / "contact_camera.png").string(),
                 env::contact_sheet(cam_sheet.data(), static_cast<int>(cam_keep.size()), Res, Res, 8));
  env::write_png((dir / "contact_topdown.png").string(),
                 env::contact_sheet(td_sheet.data(), static_cast<int>(td_keep.size()), td.width(), td.height(), 4));
  if (!o.quiet)
    std::printf("pig render: wrote %d frames (%s), return %.3f, cost %.1f, goals %d, episodes ended %d\n", frames,
                o.back ? "camera, camera_back, topdown" : "camera, topdown", ret, cost, goals, episodes);
  return kExitOk;
}

}  // namespace

int cmd_render(int argc, char** argv) {
  Options o;
  try {
    o = parse(argc, argv);
  } catch (const UsageError& err) {
    std::fprintf(stderr, "pig render: %s\n\n%s", err.what(), render_usage());
    return kExitUsage;
  }
  if (o.task == "--help") {
    std::fputs(render_usage(), stdout);
    return kExitOk;
  }
  try {
    env::make_env(o.task, o.seed);
  } catch (const pig::Error& err) {
    std::fprintf(stderr, "pig render: %s\n", err.what());
    return kExitUsage;
  }
  try {
    switch (o.res) {
      case 64: return o.supersample ? run<64, true>(o) : run<64, false>(o);
      case 128: return o.supersample ? run<128, true>(o) : run<128, false>(o);
      case 256: return o.supersample ? run<256, true>(o) : run<256, false>(o);
      default: return o.supersample ? run<512, true>(o) : run<512, false>(o);
    }
  } catch (const std::exception& err) {
    std::fprintf(stderr, "pig render: %s\n", err.what());
    return kExitFailure;
  }
}

}  // namespace pig::tools
