// bench_camera: cost per 640x480 frame of the camera source's per-frame work (Haar face
// search near the last box, or over the whole frame; dlib 68 landmarks; solvePnP; the eye
// rules), on one core (the process pins itself to CPU 0), median and p99 over R runs of a
// generated 20 s drive at 30 fps (blinks, a closure, small head turns), each run with its
// own noise seed (wall time and the thread's CPU time, which a shared machine inflates less);
// then the resident memory: before and after loading the landmark model,
// and after the runs. Usage: bench_camera [RUNS=5] [PHOTO=astronaut.png]
//                            bench_camera --write-video FILE.avi  (a 30 s 640x480 drive for safescad-monitor)
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "camera_scenes.hpp"
#include "safescad/monitor/face.hpp"

using namespace safescad;
using namespace safescad::monitor;
namespace cs = safescad::camera_scenes;

namespace {
double rss_mib() {
  std::ifstream in("/proc/self/status");
  std::string k;
  while (in >> k) {
    if (k == "VmRSS:") {
      double kb;
      in >> kb;
      return kb / 1024.0;
    }
    in.ignore(1 << 12, '\n');
  }
  return 0;
}

double cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) / 1e6;
}

double q(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())))];
}
}  // namespace

int main(int argc, char** argv) {
  if (argc == 3 && std::string(argv[1]) == "--write-video") {
    // The same drive as a 640x480 MJPG file, for measuring safescad-monitor itself.
    const auto m = load_landmark_model(FaceSettings{}.landmarks);
    cs::FaceScene scene(cs::photo_path("astronaut.png"), *m, {640, 480});
    cs::Script sc;
    sc.fps = 30;
    sc.open(12.0, 3.0, 1.0, 5).closure(0.8).open(3.0).open(14.0, 2.5, 0.5, 5);
    cs::write_video(scene, sc, argv[2]);
    return 0;
  }
  const int runs = argc > 1 ? std::stoi(argv[1]) : 5;
  const std::string photo = argc > 2 ? argv[2] : "astronaut.png";
  cpu_set_t one;
  CPU_ZERO(&one);
  CPU_SET(0, &one);
  sched_setaffinity(0, sizeof one, &one);

  const double rss0 = rss_mib();
  const auto t0 = std::chrono::steady_clock::now();
  const auto model = load_landmark_model(FaceSettings{}.landmarks);
  const double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double rss_model = rss_mib();

  cs::FaceScene scene(cs::photo_path(photo), *model, {640, 480});
  cs::Script sc;
  sc.fps = 30;
  sc.open(12.0, 3.0, 1.0, 5).closure(0.8).open(3.0);
  cs::FaceScene::Spec turn;
  turn.yaw_deg = 10;
  sc.hold(2.0, turn).open(2.0, 1.0, 0.3, 5);
  std::printf("bench_camera: %s, %zu frames of 640x480 at 30 fps per run, %d runs, one core\n", photo.c_str(),
              sc.frames.size(), runs);
  std::printf("landmark model: load %.2f s, resident +%.1f MiB (file 99.7 MB)\n", load_s, rss_model - rss0);

  std::vector<double> tracked_all, full_all, cpu_all;
  double rss_peak = 0;
  for (int r = 0; r < runs; ++r) {
    cv::RNG rng(1000 + static_cast<uint64_t>(r));
    FaceSettings fs;
    EyeSettings es;
    FacePipeline face(fs, model);
    EyeStateTracker eyes(es);
    std::vector<double> tracked, full, cpu;
    for (size_t i = 0; i < sc.frames.size(); ++i) {
      const cv::Mat frame = scene.render(sc.frames[i], rng);  // not timed
      const auto t = static_cast<int64_t>(i) * 33'333'333;
      const double c0 = cpu_ms();
      const auto a = std::chrono::steady_clock::now();
      const FaceResult f = face.process(frame, t);
      eyes.update(f.eye);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count();
      (f.tracked ? tracked : full).push_back(ms);
      if (f.tracked) cpu.push_back(cpu_ms() - c0);
    }
    // The whole-frame search alone (every frame searched afresh): the cost after a miss.
    for (size_t i = 0; i < 60; ++i) {
      const cv::Mat frame = scene.render(sc.frames[i], rng);
      face.reset();
      const auto a = std::chrono::steady_clock::now();
      eyes.update(face.process(frame, 0).eye);
      full.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
    }
    rss_peak = std::max(rss_peak, rss_mib());
    std::printf(
        "run %d: tracked frames %zu wall median %.2f ms p99 %.2f ms, CPU median %.2f ms p99 %.2f ms; "
        "whole-frame search median %.2f ms p99 %.2f ms; blinks %llu microsleeps %llu\n",
        r, tracked.size(), q(tracked, 0.5), q(tracked, 0.99), q(cpu, 0.5), q(cpu, 0.99), q(full, 0.5), q(full, 0.99),
        static_cast<unsigned long long>(eyes.totals().blinks),
        static_cast<unsigned long long>(eyes.totals().microsleeps));
    tracked_all.insert(tracked_all.end(), tracked.begin(), tracked.end());
    cpu_all.insert(cpu_all.end(), cpu.begin(), cpu.end());
    full_all.insert(full_all.end(), full.begin(), full.end());
  }
  std::printf(
      "all runs: tracked wall median %.2f ms p99 %.2f ms, CPU median %.2f ms p99 %.2f ms (%zu frames); "
      "whole-frame search wall median %.2f ms p99 %.2f ms\n",
      q(tracked_all, 0.5), q(tracked_all, 0.99), q(cpu_all, 0.5), q(cpu_all, 0.99), tracked_all.size(),
      q(full_all, 0.5), q(full_all, 0.99));
  std::printf(
      "resident: start %.1f MiB, with model %.1f MiB, peak after runs %.1f MiB; beyond the model %.1f MiB "
      "(includes the scene generator's 11 cached 640x480 frames, %.1f MiB)\n",
      rss0, rss_model, rss_peak, rss_peak - (rss_model - rss0), 11.0 * 640 * 480 * 3 / (1 << 20));
  return 0;
}
