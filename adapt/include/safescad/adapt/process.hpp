// The plain-value parts of safescad-adapt (docs/adaptation.md, "The safescad-adapt
// process"), testable without DDS: its configuration (adapt.toml), its state file (the
// counts and reference rates that survive a restart) and the input tracker that turns the
// Attentiveness and ActuatorCommand streams into Adapter::observe()/interrupt() calls.
#pragma once
#include <cstdint>
#include <optional>
#include <string>

#include "safescad/adapt/adapter.hpp"
#include "safescad/controller_table.hpp"

namespace safescad::adapt {

struct AdaptProcessConfig {
  std::string spec_file;          ///< shipped spec (prior); "": deploy/spec/default-instance.toml
  std::string table_file;         ///< running table at start; "": the built-in default table
  std::string table_private_key;  ///< PEM key the adapted tables are signed with; "": unsigned
  std::string table_public_key;   ///< tables seen on the topic are believed only if signed by it
  std::string state_file;         ///< counts persisted here; "": not persisted
  double publish_interval_s = 60;  ///< journey seconds between RateEstimate samples
  double save_interval_s = 600;    ///< journey seconds between state saves (also after a swap and at exit)
  double input_silence_s = 2;      ///< no Attentiveness for this long: observation interrupted
  AdapterConfig adapter;           ///< [estimator], [deviation], [resynthesis], check_interval_s
};
/// Reads `path` ("" = all defaults) strictly: unknown keys, wrong types and out-of-range
/// values throw StartupError naming the file, the key and the value.
AdaptProcessConfig load_adapt_config(const std::string& path);

/// What the state file holds.
struct AdaptState {
  std::string spec_id;            ///< the shipped spec the counts belong to
  EstimatorCounts counts;
  synth::Spec reference;          ///< the rates the running table was last judged under
  int resyntheses = 0;
  std::optional<ControllerTable> running;  ///< the running table when saved
  uint64_t tables_published = 0;
};
/// JSON text of the state ("format": "safescad-adapt-state", "format_version": 1).
std::string state_to_json(const AdaptState& s);
/// Parses a state; `shipped` gives the dimensions and the reference's text fields. Every
/// problem throws StartupError naming `source` and what is wrong.
AdaptState parse_state_json(const std::string& text, const std::string& source, const synth::Spec& shipped);
/// Loads the state file; nullopt when it does not exist. A file that exists but cannot be
/// read or parsed, or belongs to another spec, throws StartupError naming it (the caller
/// refuses to start and leaves it untouched).
std::optional<AdaptState> load_state_file(const std::string& path, const synth::Spec& shipped);
/// Writes atomically: `<path>.tmp` then rename. Throws std::runtime_error naming the file.
void save_state_file(const AdaptState& s, const std::string& path);

/// Feeds the adapter from the two input streams. Levels: 0..n-1, or -1 for unknown. The
/// combination in force is the newest command's; before the first command it is 0 (the
/// effectors' initial state: nominal speed, no alert). Times are journey seconds (the
/// samples' stamps) and are clamped to be non-decreasing (two publishers' clocks).
class InputTracker {
 public:
  InputTracker(Adapter& a, const Dimensions& dims) : a_(a), dims_(dims) {}
  /// An Attentiveness sample at t. Unknown (-1) interrupts observation.
  void on_level(double t, int level);
  /// An ActuatorCommand at t; returns false (and changes nothing) when alerts/speed are
  /// outside the dimensions. A minimum-risk manoeuvre is outside the table's model: it
  /// interrupts observation until a command without it.
  bool on_command(double t, uint32_t alerts, int speed_level, bool mrm);
  /// No input since the last sample (silence detected): interrupts at the last sample's time.
  void on_silence();
  /// Journey time up to which the adapter has been fed (the last sample's time).
  double fed_until() const noexcept { return last_t_; }
  bool observing() const noexcept { return observing_; }
  uint64_t interruptions() const noexcept { return interruptions_; }
  int combination() const noexcept { return combination_; }

 private:
  double clamp(double t) noexcept { return last_t_ = t > last_t_ ? t : last_t_; }
  void interrupt(double t);
  Adapter& a_;
  Dimensions dims_;
  double last_t_ = -1e300;
  int level_ = -1;
  int combination_ = 0;
  bool mrm_ = false;
  bool observing_ = false;
  uint64_t interruptions_ = 0;
};

}  // namespace safescad::adapt
