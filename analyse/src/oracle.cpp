#include "safescad/analyse/oracle.hpp"

namespace safescad::analyse {

Assessment OracleAnalyser::assess(const Features&, const msg::SensorSample& s) noexcept {
  Assessment a;
  a.from_ground_truth = true;
  a.level = Level::Unknown;
  if (s.truth_valid && s.true_level >= safescad_msg_LEVEL_ATTENTIVE && s.true_level <= safescad_msg_LEVEL_UNKNOWN)
    a.level = static_cast<Level>(static_cast<int>(s.true_level));
  return a;
}

}  // namespace safescad::analyse
