// safescad-monitor: the monitor stage (the node is monitor/src/node.cpp).
#include "safescad/monitor/node.hpp"
#include "safescad/stage.hpp"

int main(int argc, char** argv) {
  safescad::monitor::NodeOptions o;
  return safescad::run_stage(
      "monitor",
      "safescad-monitor: sensor stage of the Safe-SCAD loop (simulated driver and vehicle, CSV replay, or a camera)",
      argc, argv,
      [&](CLI::App& app) {
        app.add_option("--source", o.source, "sensor source: sim (built-in simulator, default), replay or camera")
            ->check(CLI::IsMember({"sim", "replay", "camera"}));
        app.add_option(
            "--replay", o.replay,
            "CSV drive to replay (with --source replay; with camera: the non-camera fields; docs/monitor.md)");
        app.add_option("--device", o.device, "camera: V4L2 device index N (/dev/videoN; needs --time-scale 1)")
            ->check(CLI::Range(0, 255));
        app.add_option("--video", o.video, "camera: a video file, played at its own frame rate on the journey clock");
        app.add_option("--features-out", o.features_out,
                       "camera: write every derived sample to this CSV file (the replay format)");
        app.add_option("--record", o.record, "write every published sample to this CSV file");
        app.add_option("--rate", o.rate_hz, "sample rate in journey-time Hz (default 10)");
        app.add_option("--journey", o.journey_s, "journey length in journey seconds; 0: until stopped (default 14400)");
        app.add_option("--seed", o.seed, "simulator seed (driver path, driver traits, noise)");
        app.add_option("--driver-script", o.driver_script,
                       "force the hidden level instead of the CTMC: \"0:A,10:S,30:I\" (journey s:level)");
      },
      [&](const safescad::CommonOptions& c, safescad::ShutdownSignal& s) {
        return safescad::monitor::run_node(c, o, s);
      });
}
