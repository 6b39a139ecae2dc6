// Fuzz target: the controller table JSON format (files and what safescad-table publishes).
// A table that is accepted must validate, and write back to a file that reads to the same
// table (same digest).
#include "../fuzz_support.hpp"
#include "safescad/controller_table.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  fuzz::refuse_cleanly<StartupError>([&] {
    auto t = parse_table_json(fuzz::as_text(data, size), "table.json");
    if (!t) return;
    if (auto v = validate(*t); !v) fuzz::finding("accepted table does not validate", v.error().message.c_str());
    auto back = parse_table_json(to_json_text(*t), "table.json (written back)");
    if (!back) fuzz::finding("written table does not read back", back.error().message.c_str());
    if (back->sha256 != t->sha256 || back->options != t->options) fuzz::finding("table round trip", t->id.c_str());
  });
  return 0;
}
