#include "safescad/monitor/csv.hpp"

#include <charconv>
#include <cstdio>
#include <cmath>
#include <set>

#include "safescad/result.hpp"

namespace safescad::monitor {

namespace {
constexpr std::string_view kTimeColumn = "t_s";
constexpr std::string_view kTruthColumn = "true_level";

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> cells;
  size_t pos = 0;
  for (;;) {
    const size_t c = line.find(',', pos);
    cells.push_back(line.substr(pos, c == std::string_view::npos ? std::string_view::npos : c - pos));
    if (c == std::string_view::npos) return cells;
    pos = c + 1;
  }
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::string column_name(int col) {
  if (col == CsvLayout::kTime) return std::string(kTimeColumn);
  if (col == CsvLayout::kTruth) return std::string(kTruthColumn);
  return std::string(kFieldNames[static_cast<size_t>(col)]);
}

/// Parses a finite decimal number; from_chars also accepts "nan"/"inf", which we refuse.
std::optional<double> number(std::string_view s, bool& non_finite) {
  double v = 0;
  non_finite = false;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc() || ptr != s.data() + s.size()) return std::nullopt;
  if (!std::isfinite(v)) {
    non_finite = true;
    return std::nullopt;
  }
  return v;
}

void append_number(std::string& out, float v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest form that reads back exactly
  out.append(buf, r.ptr);
}
}  // namespace

const FieldRange& field_range(Field f) noexcept {
  static const FieldRange ranges[kFieldCount] = {
      {-90, 90, false},    // gaze_x_deg
      {-90, 90, false},    // gaze_y_deg
      {0, 60000, false},   // fixation_ms
      {0.5, 10, false},    // pupil_mm
      {0, 1, false},       // eye_closure
      {0, 250, true},      // heart_rate_bpm: > 0
      {0, 3000, true},     // rr_ms: > 0
      {0, 100, false},     // skin_conductance_us
      {0, 300, false},     // speed_kmh (above 300 is impossible for this car)
      {-720, 720, false},  // steering_deg
      {-10, 10, false},    // lane_offset_m
      {0, 1, false},       // throttle
      {0, 1, false},       // brake
  };
  return ranges[static_cast<size_t>(f)];
}

Result<CsvLayout> parse_csv_header(std::string_view line, std::string_view file) {
  const std::string where = std::string(file) + ":1: header: ";
  CsvLayout layout;
  std::set<int> seen;
  if (trim(line).empty()) return make_error(where + "missing (the first line must name the columns)");
  const auto cells = split(line);
  for (size_t i = 0; i < cells.size(); ++i) {
    const std::string_view name = trim(cells[i]);
    int col;
    if (name == kTimeColumn) {
      col = CsvLayout::kTime;
    } else if (name == kTruthColumn) {
      col = CsvLayout::kTruth;
      layout.has_truth = true;
    } else {
      col = -100;
      for (int f = 0; f < kFieldCount; ++f)
        if (kFieldNames[static_cast<size_t>(f)] == name) col = f;
      if (col == -100)
        return make_error(where + "column " + std::to_string(i + 1) + " '" + std::string(name) +
                          "' is not a known column");
    }
    if (!seen.insert(col).second)
      return make_error(where + "column " + std::to_string(i + 1) + " '" + std::string(name) + "' appears twice");
    layout.columns.push_back(col);
  }
  if (!seen.count(CsvLayout::kTime)) return make_error(where + "column 't_s' missing");
  for (int f = 0; f < kFieldCount; ++f)
    if (!seen.count(f))
      return make_error(where + "column '" + std::string(kFieldNames[static_cast<size_t>(f)]) + "' missing");
  return layout;
}

Result<Sample> parse_csv_row(const CsvLayout& layout, std::string_view line, std::string_view file, size_t line_no) {
  const std::string where = std::string(file) + ":" + std::to_string(line_no) + ": ";
  const auto cells = split(line);
  if (cells.size() != layout.columns.size())
    return make_error(where + std::to_string(cells.size()) + " cells, the header has " +
                      std::to_string(layout.columns.size()));
  Sample s;
  bool have_time = false;
  for (size_t i = 0; i < cells.size(); ++i) {
    const int col = layout.columns[i];
    const std::string_view cell = trim(cells[i]);
    auto bad = [&](const std::string& what) {
      return make_error(where + "column " + std::to_string(i + 1) + " '" + column_name(col) + "': value '" +
                        std::string(cell) + "' " + what);
    };
    if (col == CsvLayout::kTruth) {
      if (cell.empty()) continue;
      if (cell != "A" && cell != "S" && cell != "I") return bad("is not a level (A, S, I or empty)");
      s.truth = parse_level(cell).value();
      continue;
    }
    if (cell.empty()) {
      if (col == CsvLayout::kTime) return bad("is empty; every row needs its journey time");
      continue;  // dropout: the valid bit stays clear
    }
    bool non_finite = false;
    const auto v = number(cell, non_finite);
    if (!v) return bad(non_finite ? "is not finite" : "is not a number");
    if (col == CsvLayout::kTime) {
      if (*v < 0 || *v > 1e9) return bad("is outside [0, 1e9] seconds");
      s.t_ns = static_cast<int64_t>(std::llround(*v * 1e9));
      have_time = true;
      continue;
    }
    const Field f = static_cast<Field>(col);
    const FieldRange& r = field_range(f);
    if (*v > r.hi || *v < r.lo || (r.lo_exclusive && *v == r.lo)) {
      char range[96];
      std::snprintf(range, sizeof range, "is outside %s%g, %g]", r.lo_exclusive ? "(" : "[", r.lo, r.hi);
      return bad(range);
    }
    s.set(f, static_cast<float>(*v));
  }
  if (!have_time) return make_error(where + "no t_s");
  return s;
}

std::string csv_header() {
  std::string h(kTimeColumn);
  for (auto n : kFieldNames) {
    h += ',';
    h += n;
  }
  h += ',';
  h += kTruthColumn;
  return h;
}

std::string format_csv_row(const Sample& s) {
  std::string out;
  out.reserve(160);
  // Exact decimal journey seconds (ns resolution), trailing zeros dropped.
  char t[40];
  std::snprintf(t, sizeof t, "%lld.%09lld", static_cast<long long>(s.t_ns / 1'000'000'000),
                static_cast<long long>(s.t_ns % 1'000'000'000));
  std::string_view tv(t);
  while (tv.back() == '0') tv.remove_suffix(1);
  if (tv.back() == '.') tv.remove_suffix(1);
  out.append(tv);
  for (int f = 0; f < kFieldCount; ++f) {
    out += ',';
    if (s.valid(static_cast<Field>(f))) append_number(out, s.value[static_cast<size_t>(f)]);
  }
  out += ',';
  if (s.truth && *s.truth != Level::Unknown) out += level_name(*s.truth);
  return out;
}

CsvReader::CsvReader(const std::string& path) : path_(path), in_(path) {
  if (!in_) throw StartupError("replay file " + path + ": cannot open for reading");
  std::string header;
  if (!std::getline(in_, header))
    throw StartupError("replay file " + path + ":1: empty file (a header row is required)");
  line_ = 1;
  layout_ = parse_csv_header(header, path).value_or_throw();
}

std::optional<Result<Sample>> CsvReader::next() {
  std::string line;
  while (std::getline(in_, line)) {
    ++line_;
    if (trim(line).empty()) continue;  // blank lines (e.g. at the end) carry nothing
    auto r = parse_csv_row(layout_, line, path_, line_);
    if (r && last_t_ && r->t_ns <= *last_t_) {
      size_t col = 0;
      while (layout_.columns[col] != CsvLayout::kTime) ++col;
      const std::string_view cell = trim(split(line)[col]);
      return Result<Sample>(make_error(path_ + ":" + std::to_string(line_) + ": column " + std::to_string(col + 1) +
                                       " 't_s': value '" + std::string(cell) +
                                       "' is not after the previous row's t_s"));
    }
    if (r) last_t_ = r->t_ns;
    return r;
  }
  return std::nullopt;
}

CsvWriter::CsvWriter(const std::string& path) : path_(path), out_(path, std::ios::trunc) {
  if (!out_) throw StartupError("record file " + path + ": cannot open for writing");
  out_ << csv_header() << '\n';
}

void CsvWriter::write(const Sample& s) { out_ << format_csv_row(s) << '\n'; }
void CsvWriter::flush() { out_.flush(); }

}  // namespace safescad::monitor
