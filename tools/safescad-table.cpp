// safescad-table: the operator's tool for controller tables. `validate` checks a file
// as the planner would; `publish` puts a table on the ControllerTable topic (reliable,
// transient-local), so a running planner hot-swaps to it, with the table's detached
// signature (<file>.sig, from safescad-sign) in the message so planners that require
// signed tables (plan.toml table_public_key) accept it.
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <thread>

#include <CLI/CLI.hpp>

#include "safescad/controller_table.hpp"
#include "safescad/stage.hpp"
#include "safescad/table_message.hpp"
#include "safescad/table_signature.hpp"
#include "safescad/topics.hpp"

using namespace safescad;

int main(int argc, char** argv) {
  CLI::App app{"safescad-table: validate controller table files and publish them to running planners."};
  app.require_subcommand(1);
  std::string file;
  auto* v = app.add_subcommand("validate", "check a table file (exit 0 when valid)");
  v->add_option("file", file, "table file")->required();
  int dims[3] = {3, 2, 2};
  v->add_option("--levels", dims[0], "expected n");
  v->add_option("--alerts", dims[1], "expected m");
  v->add_option("--speeds", dims[2], "expected q");

  auto* p = app.add_subcommand("publish", "publish a table on the ControllerTable topic");
  p->add_option("file", file, "table file")->required();
  uint32_t domain = 0;
  std::string vehicle = "vehicle-1";
  double wait_s = 5.0, linger_s = 1.0;
  bool unchecked = false;
  p->add_option("--domain", domain, "DDS domain id")->check(CLI::Range(0, 230));
  p->add_option("--vehicle", vehicle, "vehicle id");
  p->add_option("--wait", wait_s, "seconds to wait for a planner to match");
  p->add_option("--linger", linger_s, "seconds to stay up after writing, so reliable delivery completes");
  p->add_flag("--unchecked", unchecked,
              "publish even if the table does not validate (for testing that planners reject it)");
  std::string signature;
  bool unsigned_table = false;
  p->add_option("--signature", signature, "detached signature file (default: <file>.sig when it exists)");
  p->add_flag("--unsigned", unsigned_table, "publish without a signature even if <file>.sig exists");
  CLI11_PARSE(app, argc, argv);

  try {
    if (v->parsed()) {
      auto t = load_table_file(file);
      if (!t) {
        std::fprintf(stderr, "safescad-table: %s\n", t.error().message.c_str());
        return 1;
      }
      if (auto r = validate_for(*t, Dimensions{dims[0], dims[1], dims[2]}); !r) {
        std::fprintf(stderr, "safescad-table: %s: %s\n", file.c_str(), r.error().message.c_str());
        return 1;
      }
      std::printf("%s: valid table '%s' version %u, sha256 %s\n", file.c_str(), t->id.c_str(), t->version,
                  t->sha256.c_str());
      return 0;
    }
    ControllerTable t;
    if (unchecked) {
      // Read the JSON without validation: the point is to send a bad table.
      std::ifstream in(file);
      if (!in) throw StartupError("cannot open " + file);
      const auto j = nlohmann::json::parse(in);
      t.id = j.at("id").get<std::string>();
      t.version = j.at("version").get<uint32_t>();
      t.dims = Dimensions{j.at("dimensions").at("levels").get<int>(), j.at("dimensions").at("alerts").get<int>(),
                          j.at("dimensions").at("speeds").get<int>()};
      t.options = j.at("options").get<std::vector<uint16_t>>();
      t.spec_id = j.value("spec_id", "");
      t.sha256 = j.value("sha256", "");
    } else {
      t = load_table_file(file).value_or_throw();
    }
    if (vehicle.empty() || vehicle.size() > 16) throw StartupError("--vehicle must be 1..16 characters");
    // The signature travels in the message; it must belong to this table (the planner
    // checks that it verifies with its key).
    if (signature.empty() && !unsigned_table && std::filesystem::exists(signing::signature_path(file)))
      signature = signing::signature_path(file);
    if (!signature.empty() && unsigned_table) throw StartupError("--signature and --unsigned exclude each other");
    std::optional<signing::TableSignature> sig;
    if (!signature.empty()) {
      sig = signing::load(signature).value_or_throw();
      if (sig->table_id != t.id || sig->table_version != t.version)
        throw StartupError(signature + " is the signature of table '" + sig->table_id + "' v" +
                           std::to_string(sig->table_version) + ", not of '" + t.id + "' v" +
                           std::to_string(t.version));
      if (!unchecked && sig->sha256 != t.sha256)
        throw StartupError(signature + ": signed sha256 " + sig->sha256 + " is not the table's " + t.sha256);
    }
    dds::Participant pp(domain);
    dds::Topic<msg::ControllerTable> topic(pp);
    dds::Writer<msg::ControllerTable> w(
        pp, topic, dds::Qos(dds::TopicTraits<msg::ControllerTable>::profile, event_qos_settings()));
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
    while (w.matched_readers() == 0 && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const uint32_t matched = w.matched_readers();
    TableMessage tm;
    Stamper st;
    if (sig)
      to_message(t, vehicle, st.next(0), tm, sig->signature, sig->key_id);
    else
      to_message(t, vehicle, st.next(0), tm);
    w.write(tm.m).value_or_throw();
    std::printf("published table '%s' version %u (%s) to %u planner(s) on domain %u\n", t.id.c_str(), t.version,
                sig ? ("signed, key-id " + sig->key_id).c_str() : "unsigned", matched, domain);
    std::fflush(stdout);
    std::this_thread::sleep_for(std::chrono::duration<double>(linger_s));
    return matched ? 0 : 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "safescad-table: %s\n", e.what());
    return 2;
  }
}
