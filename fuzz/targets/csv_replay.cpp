// Fuzz target: the monitor's CSV replay format, read through CsvReader exactly as the
// replay source does (header, then row by row; every row error is a Result). An accepted
// row must format back to a row that parses to the same sample.
#include "../fuzz_support.hpp"
#include "safescad/monitor/csv.hpp"
#include "safescad/result.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace safescad;
  using namespace safescad::monitor;
  const std::string& path = fuzz::input_file(fuzz::as_text(data, size), "-drive.csv");
  fuzz::refuse_cleanly<StartupError>([&] {
    CsvReader reader(path);
    auto layout = parse_csv_header(csv_header(), "canonical");
    if (!layout) fuzz::finding("canonical header refused", layout.error().message.c_str());
    for (int rows = 0; rows < 100000; ++rows) {
      auto r = reader.next();
      if (!r) break;
      if (!*r) continue;  // a rejected row: the replay source logs it and goes on
      const Sample& s = r->value();
      const std::string line = format_csv_row(s);
      auto again = parse_csv_row(*layout, line, "written back", 2);
      if (!again) fuzz::finding("formatted row does not parse", (line + ": " + again.error().message).c_str());
      if (again->t_ns != s.t_ns || again->value != s.value || again->valid_mask != s.valid_mask)
        fuzz::finding("row round trip", line.c_str());
    }
  });
  return 0;
}
