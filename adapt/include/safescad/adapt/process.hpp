// The plain-value parts of safescad-adapt (docs/adaptation.md, "The safescad-adapt
// process"), testable without DDS: its configuration (adapt.toml), its state file (the
// counts and reference rates that survive a restart) and the input tracker that turns the
// Attentiveness and ActuatorCommand streams into Adapter::observe()/interrupt() calls.
#pragma once
#include <cstdint>
#include <map>
#include <set>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "safescad/adapt/adapter.hpp"
#include "safescad/controller_table.hpp"

namespace safescad::adapt {

struct AdaptProcessConfig {
  std::string spec_file;           ///< shipped spec (prior); "": deploy/spec/default-instance.toml
  std::string table_file;          ///< running table at start; "": the built-in default table
  std::string table_private_key;   ///< PEM key the adapted tables are signed with; "": unsigned
  std::string table_public_key;    ///< tables seen on the topic are believed only if signed by it
  std::string state_file;          ///< counts persisted here; "": not persisted
  double publish_interval_s = 60;  ///< journey seconds between RateEstimate samples
  double save_interval_s = 600;    ///< journey seconds between state saves (also after a swap and at exit)
  double input_silence_s = 2;      ///< no Attentiveness for this long: observation interrupted
  /// Reported levels held shorter than this are transients of one change (ReportDebouncer);
  /// 0: every report change is a level change.
  double report_settle_s = 4;
  AdapterConfig adapter;  ///< [estimator], [deviation], [resynthesis], check_interval_s
};
/// Reads `path` ("" = all defaults) strictly: unknown keys, wrong types and out-of-range
/// values throw StartupError naming the file, the key and the value.
AdaptProcessConfig load_adapt_config(const std::string& path);

/// What the state file holds.
struct AdaptState {
  std::string spec_id;  ///< the shipped spec the counts belong to
  EstimatorCounts counts;
  synth::Spec reference;  ///< the rates the running table was last judged under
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

/// Between the reported level and the estimator (docs/adaptation.md, "Reported levels"): an
/// analyser publishes a two-level change A -> I as A -> S -> I (the intermediate S for 1-3 s)
/// and may flicker (A -> S -> A), so the reported path has more, and other, changes than the
/// driver made. A reported level counts once it has held for `settle_s`; levels held shorter
/// are transients. A chain of report changes, each within settle_s of the previous one, is
/// one transition from the last settled level to the level that settles (A -> S -> I: one
/// A -> I; A -> S -> A: none), counted at the chain's first report change under the
/// combination in force before it; the chain's time is exposure of the settled level, split
/// by the combinations in force. Observations are held back until their chain resolves, so
/// the adapter lags the input by settle_s, or by the chain's length plus settle_s; an
/// interruption ends observation settle_s before it (or at an unsettled chain's start).
/// settle_s = 0: everything passes through unchanged.
class ReportDebouncer {
 public:
  ReportDebouncer(Adapter& a, double settle_s);
  /// As Adapter::observe (non-decreasing t). `exact`: the level is the simulator's ground
  /// truth (the oracle analyser, Attentiveness.from_ground_truth), which has no perception
  /// artefacts: it passes through at once (a pending chain is resolved first).
  void observe(double t, int level, int combination, bool exact = false);
  /// As Adapter::interrupt, but observation ends at settled_until(t): settle_s before t, or
  /// at an unsettled chain's first report change (which transition the driver made is
  /// unknown; the chain is dropped).
  void interrupt(double t);
  /// Time has reached t with no new report: resolves a chain whose last level has held settle_s.
  void release(double t);
  /// The time up to which the adapter has been fed, given the input has reached t: t -
  /// settle_s, or an unsettled chain's first change if earlier (t for ground truth or 0).
  double settled_until(double t) const noexcept;
  bool pending() const noexcept { return !chain_.empty(); }
  double settle_s() const noexcept { return settle_; }
  /// Chains of two or more report changes resolved to one transition.
  uint64_t merged() const noexcept { return merged_; }
  /// Chains that returned to the settled level (no transition counted).
  uint64_t cancelled() const noexcept { return cancelled_; }
  /// Chains dropped by an interruption before they settled.
  uint64_t dropped() const noexcept { return dropped_; }

 private:
  struct Event {
    double t;
    int level, combination;
  };
  void resolve();
  void pass(const Event& e);     // into the delay line
  void forward(const Event& e);  // to the adapter
  Adapter& a_;
  double settle_;
  std::vector<Event> chain_;  // the unsettled chain, from its first change
  std::vector<Event> held_;   // settled events younger than settle_s (the delay line)
  double now_ = -1e300, last_fwd_ = -1e300;
  bool exact_ = false;
  int settled_ = -1;  // the level last passed on; -1: not observing
  double last_change_ = 0;
  int changes_ = 0;
  uint64_t merged_ = 0, cancelled_ = 0, dropped_ = 0;
};

/// Feeds the adapter from the two input streams. Levels: 0..n-1, or -1 for unknown. The
/// combination in force is the newest command's; before the first command it is 0 (the
/// effectors' initial state: nominal speed, no alert). Times are journey seconds (the
/// samples' stamps) and are clamped to be non-decreasing (two publishers' clocks). Level
/// changes pass through a ReportDebouncer with `settle_s` (0: none).
class InputTracker {
 public:
  InputTracker(Adapter& a, const Dimensions& dims, double settle_s = 0) : deb_(a, settle_s), dims_(dims) {}
  /// An Attentiveness sample at t. Unknown (-1) interrupts observation. `ground_truth`: the
  /// level is the simulator's truth (Attentiveness.from_ground_truth): not debounced.
  void on_level(double t, int level, bool ground_truth = false);
  /// An ActuatorCommand at t; returns false (and changes nothing) when alerts/speed are
  /// outside the dimensions. A minimum-risk manoeuvre is outside the table's model: it
  /// interrupts observation until a command without it.
  bool on_command(double t, uint32_t alerts, int speed_level, bool mrm);
  /// No input since the last sample (silence detected): interrupts at the last sample's time.
  void on_silence();
  /// Journey time up to which the adapter has been fed: the last sample's time, or the start
  /// of a report chain that has not settled yet.
  double fed_until() const noexcept { return deb_.settled_until(last_t_); }
  const ReportDebouncer& debouncer() const noexcept { return deb_; }
  bool observing() const noexcept { return observing_; }
  uint64_t interruptions() const noexcept { return interruptions_; }
  int combination() const noexcept { return combination_; }

 private:
  double clamp(double t) noexcept { return last_t_ = t > last_t_ ? t : last_t_; }
  void interrupt(double t);
  ReportDebouncer deb_;
  Dimensions dims_;
  double last_t_ = -1e300;
  int level_ = -1;
  int combination_ = 0;
  bool mrm_ = false;
  bool observing_ = false;
  bool ground_truth_ = false;  // the last level was ground truth: its commands are not delayed either
  uint64_t interruptions_ = 0;
};

/// The tables the planner may be running, as the adaptation process learns them: its own
/// once published, and valid ones seen on the ControllerTable topic. A table becomes the
/// running one only once a plan carries its id and version, so a table the planner refused
/// (bad signature, wrong key) is never taken for the running one.
class TableCandidates {
 public:
  using Key = std::pair<std::string, uint32_t>;  // table id, version
  /// Known: a candidate already, or not newer than the running table's version.
  bool known(const Key& k, uint32_t running_version) const {
    return tables_.count(k) != 0 || k.second <= running_version;
  }
  /// A valid table seen on the topic (ours = false) or published here (ours = true).
  void offer(const ControllerTable& t, bool ours);
  struct Confirmed {
    ControllerTable table;
    bool ours;  // published by this process
  };
  /// A plan that carries table k: the candidate it names, if there is one. Candidates of
  /// that version and older are then dropped (the planner only takes newer versions).
  std::optional<Confirmed> on_plan(const Key& k);
  size_t size() const noexcept { return tables_.size(); }

 private:
  std::map<Key, ControllerTable> tables_;
  std::set<Key> ours_;
};

}  // namespace safescad::adapt
