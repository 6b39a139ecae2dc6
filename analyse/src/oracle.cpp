#include "safescad/analyse/oracle.hpp"

namespace safescad::analyse {

Assessment OracleAnalyser::assess(const Features&, const msg::SensorSample& s) noexcept {
  Assessment a;
  a.from_ground_truth = true;
  a.level = Level::Unknown;
  const int truth = raw_true_level(s);
  if (s.truth_valid && truth >= 0 && truth <= static_cast<int>(Level::Unknown)) a.level = static_cast<Level>(truth);
  return a;
}

}  // namespace safescad::analyse
