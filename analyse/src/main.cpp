// safescad-analyse: the analyse stage (the node is analyse/src/node.cpp).
#include "safescad/analyse/analyser.hpp"
#include "safescad/analyse/node.hpp"
#include "safescad/stage.hpp"

int main(int argc, char** argv) {
  safescad::analyse::NodeOptions o;
  return safescad::run_stage(
      "analyse", "safescad-analyse: sensor samples -> features -> analyser -> attentiveness level", argc, argv,
      [&](CLI::App& app) {
        app.add_option("--analyser", o.analyser,
                       "analyser to run, overriding the configuration's 'analyser' (known: " +
                           safescad::analyse::builtin_registry().names_joined() + ")");
      },
      [&](const safescad::CommonOptions& c, safescad::ShutdownSignal& s) {
        return safescad::analyse::run_node(c, o, s);
      });
}
