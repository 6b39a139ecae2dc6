// Requirement (issue 2, CSV replay): the documented column format; good rows parse, every
// kind of bad header, row or cell is rejected with file, line, column and value named; a
// recorded row reads back to the same sample.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "safescad/monitor/csv.hpp"
#include "safescad/monitor/source.hpp"

using namespace safescad;
using namespace safescad::monitor;

namespace {

const std::string kHeader = csv_header();
// t_s, 13 fields, true_level
const std::string kGood = "1.5,1.25,-2,350,4,0.05,75,800,6,60,0.1,0.02,0.25,0,A";

CsvLayout layout() { return parse_csv_header(kHeader, "drive.csv").value(); }

/// Replaces cell `col` (0-based) of kGood.
std::string with_cell(size_t col, const std::string& value) {
  std::vector<std::string> cells;
  size_t pos = 0;
  for (;;) {
    size_t c = kGood.find(',', pos);
    cells.push_back(kGood.substr(pos, c == std::string::npos ? std::string::npos : c - pos));
    if (c == std::string::npos) break;
    pos = c + 1;
  }
  cells[col] = value;
  std::string out;
  for (size_t i = 0; i < cells.size(); ++i) out += (i ? "," : "") + cells[i];
  return out;
}

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("safescad-monitor-test-" + std::to_string(::getpid()) + "-" + name))
      .string();
}

}  // namespace

TEST(MonitorCsvHeader, CanonicalHeaderNamesEveryField) {
  EXPECT_EQ(kHeader,
            "t_s,gaze_x_deg,gaze_y_deg,fixation_ms,pupil_mm,eye_closure,heart_rate_bpm,rr_ms,skin_conductance_us,"
            "speed_kmh,steering_deg,lane_offset_m,throttle,brake,true_level");
  const CsvLayout l = layout();
  EXPECT_TRUE(l.has_truth);
  EXPECT_EQ(l.columns.size(), 15u);
}

TEST(MonitorCsvHeader, AnyOrderAndOptionalTruth) {
  auto r = parse_csv_header(
      "brake,throttle,lane_offset_m,steering_deg,speed_kmh,skin_conductance_us,rr_ms,heart_rate_bpm,eye_closure,"
      "pupil_mm,fixation_ms,gaze_y_deg,gaze_x_deg,t_s",
      "f.csv");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_FALSE(r->has_truth);
  auto row = parse_csv_row(*r, "0,0.5,0,0,30,5,900,66,0.1,3.5,400,-1,2,7.25", "f.csv", 2);
  ASSERT_TRUE(row.ok()) << row.error().message;
  EXPECT_EQ(row->t_ns, 7'250'000'000);
  EXPECT_FLOAT_EQ((*row)[Field::GazeX], 2.0f);
  EXPECT_FLOAT_EQ((*row)[Field::Throttle], 0.5f);
  EXPECT_FALSE(row->truth.has_value());
}

TEST(MonitorCsvHeader, RejectsBadHeaders) {
  const std::pair<std::string, std::string> cases[] = {
      {"", "missing"},
      {kHeader + ",extra", "column 16 'extra' is not a known column"},
      {"t_s,t_s", "column 2 't_s' appears twice"},
      {kHeader.substr(4), "column 't_s' missing"},
      {"t_s,gaze_x_deg", "column 'gaze_y_deg' missing"},
  };
  for (const auto& [h, needle] : cases) {
    auto r = parse_csv_header(h, "bad.csv");
    ASSERT_FALSE(r.ok()) << h;
    EXPECT_NE(r.error().message.find(needle), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("bad.csv:1"), std::string::npos) << r.error().message;
  }
}

TEST(MonitorCsvRow, ParsesGoodRowsAndDropouts) {
  auto r = parse_csv_row(layout(), kGood, "drive.csv", 2);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->t_ns, 1'500'000'000);
  EXPECT_EQ(r->valid_mask, kAllValid);
  EXPECT_FLOAT_EQ((*r)[Field::HeartRate], 75.0f);
  EXPECT_FLOAT_EQ((*r)[Field::SpeedKmh], 60.0f);
  EXPECT_EQ(r->truth, Level::Attentive);
  // Empty cells: dropout (valid bit clear), empty truth: unknown. CRLF and spaces tolerated.
  auto d = parse_csv_row(layout(), "2, 1,,350,4,0.05,,800,6,60,0.1,0.02,0.25,0,\r", "drive.csv", 3);
  ASSERT_TRUE(d.ok()) << d.error().message;
  EXPECT_FALSE(d->valid(Field::GazeY));
  EXPECT_FALSE(d->valid(Field::HeartRate));
  EXPECT_TRUE(d->valid(Field::RrMs));
  EXPECT_EQ(d->valid_mask, kAllValid & ~(1u << 1) & ~(1u << 5));
  EXPECT_FALSE(d->truth.has_value());
  for (const char* level : {"S", "I"}) EXPECT_TRUE(parse_csv_row(layout(), with_cell(14, level), "d", 2).ok());
}

TEST(MonitorCsvRow, RejectsEveryKindOfBadRow) {
  struct Case {
    std::string row, needle;
  };
  const Case cases[] = {
      {"1,2,3", "3 cells, the header has 15"},
      {kGood + ",9", "16 cells"},
      {with_cell(0, ""), "column 1 't_s': value '' is empty"},
      {with_cell(0, "abc"), "column 1 't_s': value 'abc' is not a number"},
      {with_cell(0, "-1"), "column 1 't_s': value '-1' is outside"},
      {with_cell(1, "nan"), "column 2 'gaze_x_deg': value 'nan' is not finite"},
      {with_cell(1, "NaN"), "value 'NaN' is not"},
      {with_cell(2, "inf"), "column 3 'gaze_y_deg': value 'inf' is not finite"},
      {with_cell(2, "-inf"), "is not finite"},
      {with_cell(3, "12x"), "column 4 'fixation_ms': value '12x' is not a number"},
      {with_cell(3, "-5"), "column 4 'fixation_ms': value '-5' is outside [0, 60000]"},
      {with_cell(4, "0.1"), "column 5 'pupil_mm': value '0.1' is outside"},
      {with_cell(5, "1.5"), "column 6 'eye_closure': value '1.5' is outside [0, 1]"},
      {with_cell(6, "-70"), "column 7 'heart_rate_bpm': value '-70' is outside (0, 250]"},
      {with_cell(6, "0"), "column 7 'heart_rate_bpm': value '0' is outside (0, 250]"},
      {with_cell(7, "0"), "column 8 'rr_ms': value '0'"},
      {with_cell(8, "-1"), "column 9 'skin_conductance_us'"},
      {with_cell(9, "301"), "column 10 'speed_kmh': value '301' is outside [0, 300]"},
      {with_cell(9, "-0.5"), "column 10 'speed_kmh'"},
      {with_cell(10, "1e6"), "column 11 'steering_deg'"},
      {with_cell(11, "20"), "column 12 'lane_offset_m'"},
      {with_cell(12, "2"), "column 13 'throttle'"},
      {with_cell(13, "-0.1"), "column 14 'brake'"},
      {with_cell(14, "X"), "column 15 'true_level': value 'X' is not a level"},
      {with_cell(14, "U"), "column 15 'true_level': value 'U'"},
      {with_cell(9, "1e400"), "not a number"},
      {with_cell(9, "0x10"), "not a number"},
  };
  for (const auto& c : cases) {
    auto r = parse_csv_row(layout(), c.row, "drive.csv", 17);
    ASSERT_FALSE(r.ok()) << "accepted: " << c.row;
    EXPECT_NE(r.error().message.find(c.needle), std::string::npos) << r.error().message;
    EXPECT_EQ(r.error().message.rfind("drive.csv:17: ", 0), 0u) << r.error().message;
  }
}

TEST(MonitorCsvRow, RecordedRowReadsBackExactly) {
  Sample s;
  s.t_ns = 123'400'000'000;
  for (int f = 0; f < kFieldCount; ++f)
    s.set(static_cast<Field>(f), 0.05f * static_cast<float>(f) + 0.0123f);  // all in range
  s.set(Field::HeartRate, 71.234567f);
  s.set(Field::SpeedKmh, 59.999f);
  s.invalidate(Field::PupilMm);
  s.truth = Level::Inattentive;
  const std::string row = format_csv_row(s);
  EXPECT_EQ(row.substr(0, 6), "123.4,");
  auto r = parse_csv_row(layout(), row, "rec.csv", 2);
  ASSERT_TRUE(r.ok()) << r.error().message << " in " << row;
  EXPECT_EQ(r->t_ns, s.t_ns);
  EXPECT_EQ(r->valid_mask, s.valid_mask);
  EXPECT_EQ(r->value, s.value);
  EXPECT_EQ(r->truth, s.truth);
}

TEST(MonitorCsvReader, StreamsFileRejectingBadRowsAndTimeReversals) {
  const std::string path = temp_path("reader.csv");
  {
    std::ofstream out(path);
    out << kHeader << "\n"
        << with_cell(0, "0") << "\n"
        << with_cell(6, "-3") << "\n"  // line 3: negative heart rate
        << "\n"                        // blank line: skipped
        << with_cell(0, "0.1") << "\n"
        << with_cell(0, "0.1") << "\n"  // line 6: t_s not increasing
        << with_cell(0, "0.2") << "\n";
  }
  CsvReader reader(path);
  EXPECT_TRUE(reader.has_truth());
  auto a = reader.next();
  ASSERT_TRUE(a && a->ok());
  EXPECT_EQ((*a)->t_ns, 0);
  auto b = reader.next();
  ASSERT_TRUE(b && !b->ok());
  EXPECT_NE(b->error().message.find(path + ":3: column 7 'heart_rate_bpm': value '-3'"), std::string::npos)
      << b->error().message;
  auto c = reader.next();
  ASSERT_TRUE(c && c->ok());
  EXPECT_EQ((*c)->t_ns, 100'000'000);
  auto d = reader.next();
  ASSERT_TRUE(d && !d->ok());
  EXPECT_NE(d->error().message.find(":6: column 1 't_s': value '0.1' is not after"), std::string::npos)
      << d->error().message;
  auto e = reader.next();
  ASSERT_TRUE(e && e->ok());
  EXPECT_FALSE(reader.next().has_value());
  std::remove(path.c_str());
}

TEST(MonitorCsvReader, StartupErrorsNameTheFile) {
  EXPECT_THROW(CsvReader("/nonexistent/drive.csv"), StartupError);
  const std::string empty = temp_path("empty.csv");
  { std::ofstream out(empty); }
  try {
    CsvReader r(empty);
    FAIL() << "empty file accepted";
  } catch (const StartupError& e) {
    EXPECT_NE(std::string(e.what()).find(empty + ":1"), std::string::npos) << e.what();
  }
  const std::string bad = temp_path("badheader.csv");
  {
    std::ofstream out(bad);
    out << "t_s,speed\n";
  }
  EXPECT_THROW(CsvReader r(bad), StartupError);
  std::remove(empty.c_str());
  std::remove(bad.c_str());
}

TEST(MonitorReplaySource, ReplaysAtFileTimesCountsRejectsAndAccounts) {
  const std::string path = temp_path("replay.csv");
  {
    std::ofstream out(path);
    out << kHeader << "\n"
        << with_cell(0, "0") << "\n"                        // A, 60 km/h
        << with_cell(9, "nan").replace(0, 3, "5") << "\n"   // rejected: NaN speed
        << with_cell(14, "S").replace(0, 3, "10") << "\n"   // S from 10 s
        << with_cell(9, "350").replace(0, 3, "15") << "\n"  // rejected: impossible speed
        << with_cell(14, "I").replace(0, 3, "20") << "\n";  // I from 20 s
  }
  ReplaySource src(path, Rewards::defaults());
  std::vector<int64_t> times;
  while (auto t = src.next_sample_ns()) {
    if (*t == 10'000'000'000) src.on_command(*t, Command{0b10, 1, 30.0, false});  // acoustic, reduced
    const Sample s = src.take_sample();
    EXPECT_EQ(s.t_ns, *t);
    times.push_back(s.t_ns);
  }
  src.finish(30'000'000'000);
  EXPECT_EQ(times, (std::vector<int64_t>{0, 10'000'000'000, 20'000'000'000}));
  EXPECT_EQ(src.rejected_rows(), 2u);
  const JourneyAccount& j = src.journey();
  EXPECT_DOUBLE_EQ(j.sim_seconds(), 30.0);
  EXPECT_NEAR(j.nuisance(), 20.0 * 1.0, 1e-9);           // acoustic from 10 s
  EXPECT_NEAR(j.progress_km(), 60.0 * 30 / 3600, 1e-9);  // replayed speed held at 60
  EXPECT_NEAR(j.risk(), 10 * 0.3 + 10 * 2.0, 1e-9);      // S then I, both at reduced speed
  EXPECT_EQ(j.level_changes(), 2u);
  EXPECT_NEAR(j.time_in_level_s(Level::Semi), 10.0, 1e-9);
  EXPECT_EQ(src.stats()["rejected_rows"], 2);
  std::remove(path.c_str());
}
