// safescad-adapt: personalised adaptation at run time (the node is adapt/src/node.cpp).
#include "safescad/adapt/node.hpp"
#include "safescad/stage.hpp"

int main(int argc, char** argv) {
  safescad::adapt::NodeOptions o;
  return safescad::run_stage(
      "adapt",
      "safescad-adapt: personalised adaptation at run time. Estimates the driver's transition rates from the "
      "Attentiveness and ActuatorCommand topics, publishes the estimate on RateEstimate, and when they deviate from "
      "the rates the running table was synthesised for, re-synthesises in the background and publishes a signed "
      "table on ControllerTable if the swap rule accepts it (docs/adaptation.md).",
      argc, argv,
      [&](CLI::App& app) {
        app.add_option("--table", o.table_file, "the table the planner runs at start (overrides table_file)");
        app.add_option("--state-file", o.state_file, "file the counts are persisted in (overrides state_file)");
      },
      [&](const safescad::CommonOptions& c, safescad::ShutdownSignal& s) {
        return safescad::adapt::run_node(c, o, s);
      });
}
