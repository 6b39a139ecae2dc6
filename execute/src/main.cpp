// safescad-execute: the execute stage (the node is execute/src/node.cpp).
#include "safescad/execute/node.hpp"
#include "safescad/stage.hpp"

int main(int argc, char** argv) {
  safescad::execute::NodeOptions o;
  return safescad::run_stage(
      "execute",
      "safescad-execute: the execute stage of the Safe-SCAD loop. Turns plans into acoustic, haptic, optical and "
      "speed set-point commands, and supervises the take-over window: a driver inattentive for tau seconds gets a "
      "transition demand and the vehicle a minimum-risk manoeuvre (speed to 0).",
      argc, argv,
      [&](CLI::App& app) {
        app.add_option("--journey", o.journey_s,
                       "journey length (s): alerts raised and MRMs after it are not counted in the stats (0: no end)")
            ->check(CLI::Range(0.0, 1e9));
      },
      [&](const safescad::CommonOptions& c, safescad::ShutdownSignal& s) {
        return safescad::execute::run_node(c, o, s);
      });
}
