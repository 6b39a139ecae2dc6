// safescad-plan: the planner stage (the node is plan/src/node.cpp).
#include "safescad/plan/node.hpp"
#include "safescad/stage.hpp"

int main(int argc, char** argv) {
  safescad::plan::NodeOptions o;
  return safescad::run_stage(
      "plan",
      "safescad-plan: the planner stage of the Safe-SCAD loop. Wakes on attentiveness level changes and on a timer "
      "while the driver is not attentive, looks the next alert/speed combination up in the active controller table "
      "and publishes a Plan; swaps to newer valid tables received on the ControllerTable topic (with "
      "table_public_key set, only tables signed by that key).",
      argc, argv,
      [&](CLI::App& app) {
        app.add_option("--table", o.table_file, "controller table file (overrides table_file in the configuration)");
        app.add_option("--state-dir", o.state_dir,
                       "directory where the active table is persisted (overrides state_dir)");
        app.add_option("--inject-hang-at", o.hang_at_s,
                       "fault injection (tests): hang the planner loop at this journey time")
            ->check(CLI::Range(0.0, 1e9));
      },
      [&](const safescad::CommonOptions& c, safescad::ShutdownSignal& s) { return safescad::plan::run_node(c, o, s); });
}
