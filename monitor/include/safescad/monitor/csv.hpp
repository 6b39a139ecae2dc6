// The monitor's CSV drive format (docs/monitor.md): a header row naming the columns
// (t_s, the SensorSample signal fields, optional true_level), one sample per line, an
// empty cell meaning "invalid/dropout". Reading validates line by line; every error
// names the file, the line, the column and the value. Writing produces the same format,
// so a simulated drive can be recorded and replayed.
#pragma once
#include <cstdint>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "safescad/monitor/sample.hpp"
#include "safescad/result.hpp"

namespace safescad::monitor {

/// Plausible physical range of each field; values outside (and NaN/Inf) reject the row.
struct FieldRange {
  double lo, hi;
  bool lo_exclusive;  // e.g. heart rate must be > 0
};
const FieldRange& field_range(Field f) noexcept;

struct CsvLayout {
  static constexpr int kTime = -1;
  static constexpr int kTruth = -2;
  std::vector<int> columns;  // per column: a Field index, kTime or kTruth
  bool has_truth = false;
};

/// The header must name t_s and every signal field exactly once; true_level is optional.
Result<CsvLayout> parse_csv_header(std::string_view line, std::string_view file);
/// One data row (without its line terminator). line_no is 1-based, for messages.
Result<Sample> parse_csv_row(const CsvLayout& layout, std::string_view line, std::string_view file, size_t line_no);

std::string csv_header();  // canonical order, with true_level
std::string format_csv_row(const Sample& s);

/// Streams a file: the header is checked on open (StartupError), rows on next().
class CsvReader {
 public:
  explicit CsvReader(const std::string& path);
  /// nullopt at end of file; otherwise a sample or the error of one rejected row.
  /// Rows must have strictly increasing t_s (a row that goes back is rejected).
  std::optional<Result<Sample>> next();
  const std::string& path() const noexcept { return path_; }
  size_t line() const noexcept { return line_; }
  bool has_truth() const noexcept { return layout_.has_truth; }

 private:
  std::string path_;
  std::ifstream in_;
  CsvLayout layout_;
  size_t line_ = 0;
  std::optional<int64_t> last_t_;
};

class CsvWriter {
 public:
  explicit CsvWriter(const std::string& path);  // StartupError if it cannot be created
  void write(const Sample& s);
  void flush();

 private:
  std::string path_;
  std::ofstream out_;
};

}  // namespace safescad::monitor
