// The maintainer's review of deadline-miss logs as pictures (`backreach log --html`): one self-contained
// HTML page per kiosk (inline SVG drawn here, inline CSS, no script, nothing fetched) and a fleet page
// with one row per kiosk, worst first.
//
// Large inputs: a ReportBuilder is a LogVisitor that bins as the LogScanner streams the file, so a year of
// one kiosk's log (a million records) is read in bounded memory: fixed log-scale time histograms per stage
// (quantiles to within one bin, about 6%), misses and events per wall-clock hour (one entry per hour the
// log covers, at most kMaxHours), the worst N frames, and capped lists of identities, events and problems.
// No record is kept after it has been binned. The page is as small as the bins: a few hundred kB at most.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "firmware/base/status.hpp"
#include "firmware/log/miss_log.hpp"

namespace fw::log {

//! Frame and stage times in log-scale bins: exact below 16 us, then 16 bins per octave (about 6% wide).
struct TimeHist {
  static constexpr uint32_t kBins = 16 + 28 * 16;
  std::array<uint64_t, kBins> n{};
  uint64_t count = 0;
  uint32_t max_us = 0;
  void add(uint32_t us);
  static uint32_t binOf(uint32_t us);
  static uint64_t lowerUs(uint32_t bin);
  static uint64_t upperUs(uint32_t bin);  //!< exclusive
  //! The time below which a fraction q of the samples lie (the upper edge of its bin, at most max_us).
  uint32_t quantileUs(double q) const;
};

struct HourBin {
  uint32_t records = 0;  //!< miss and event records in this hour (any record: the kiosk was on)
  uint32_t misses = 0;
  uint32_t events = 0;  //!< health and start/stop events (not the hourly identity)
  uint8_t kinds = 0;    //!< bit k: an event of kind k
};

struct EventNote {
  EventRecord e;
  uint32_t file = 0;
};

struct WorstFrame {
  MissRecord r;
  uint32_t file = 0;  //!< index into ReportBuilder::files
};

struct FileNote {
  std::string path;
  bool header_ok = false;
  uint16_t version = 0;
  uint64_t records = 0, events = 0, bad_records = 0, skipped_bytes = 0, trailing_bytes = 0, bytes = 0;
  std::vector<std::string> problems;
  uint64_t problems_left_out = 0;
  std::string read_error;  //!< the file could not be read at all
};

class ReportBuilder final : public LogVisitor {
 public:
  static constexpr size_t kMaxHours = 1u << 17;  //!< about 15 years of hourly bins
  static constexpr size_t kMaxEvents = 200;      //!< events listed (all are counted and binned)
  static constexpr size_t kMaxIdentities = 16;   //!< distinct serials, versions, configuration hashes kept
  explicit ReportBuilder(uint32_t worst_n = 20);

  //! Call around each file's scan, in chronological order (the oldest rotated file first).
  void beginFile(const char* path);
  void endFile(const LogScanner& s);
  void fileError(const char* path, const char* why);

  void onHeader(const LogHeader& h) override;
  void onRecord(const MissRecord& r) override;
  void onEvent(const EventRecord& e) override;

  struct Version {
    std::string name;
    int64_t first_wall_ns = 0, last_wall_ns = 0;
  };

  // The results (read by the renderer).
  std::vector<FileNote> files;
  bool have_header = false;
  uint32_t stage_count = 0;
  std::array<std::string, kMaxStages> stage_names{};
  std::array<uint32_t, kMaxStages> budget_us{};
  int64_t period_ns = 0;
  uint64_t records = 0, misses = 0, no_frame = 0, dropped = 0, skipped_periods = 0, unblamed = 0;
  std::array<uint64_t, kMaxStages> blamed{}, blamed_misses{}, over_budget{};
  std::array<TimeHist, kMaxStages> stage_hist{};
  TimeHist frame_hist{};
  std::map<int64_t, HourBin> hours;  //!< UTC hour number (wall ns / 3600 s) -> bin
  uint64_t hours_left_out = 0;       //!< records in hours beyond kMaxHours (not binned)
  int64_t first_wall_ns = 0, last_wall_ns = 0;
  std::vector<WorstFrame> worst;  //!< slowest first
  // Identity and events.
  uint64_t event_records = 0, identity_records = 0, starts = 0, stops = 0, after_watchdog_reset = 0;
  std::array<uint64_t, 8> event_counts{};  //!< by kind: records
  std::array<uint64_t, 8> event_sums{};    //!< by kind: the records' counts
  std::vector<EventNote> events;           //!< the first kMaxEvents health and start/stop events
  std::vector<std::string> serials;
  std::vector<Version> versions;  //!< in order of first appearance
  std::vector<uint64_t> config_hashes;
  //! Executive frames run: from the identity records' counts where the log has them, else from the
  //! records' frame numbers (a number going back is a restart; frames after a boot's last miss are unseen).
  uint64_t framesRun() const { return frames_closed_ + boot_frames_; }
  uint64_t boots() const { return boots_; }
  std::string serial() const { return serials.empty() ? std::string() : serials.back(); }
  std::string stageName(uint32_t s) const;
  //! The stage with the most blamed misses (kNoStage when none).
  uint8_t worstStage() const;

 private:
  void hour(int64_t wall_ns, bool miss, uint8_t event_kind);
  void closeBoot();
  uint32_t worst_n_;
  uint32_t file_ = 0;
  uint64_t frames_closed_ = 0, boot_frames_ = 0, boots_ = 0;
  bool in_boot_ = false;
  uint64_t last_frame_ = 0;
};

//! A black-box dump found beside a log: the frames it holds (sensor sequence numbers).
struct DumpRef {
  std::string href;  //!< relative to the page
  uint64_t first = 0, last = 0, trigger = 0;
  std::string reason;
};

struct KioskPage {
  std::string title;       //!< e.g. the kiosk's serial or folder name
  std::string fleet_href;  //!< a link back to the fleet page ("" none)
  std::vector<DumpRef> dumps;
  double read_seconds = 0;
};
std::string renderKioskHtml(const ReportBuilder& b, const KioskPage& page);

struct FleetRow {
  std::string name, href, serial;
  std::vector<std::string> versions;
  uint64_t records = 0, misses = 0, frames = 0, bad_records = 0, trailing_bytes = 0, files = 0;
  double miss_rate = 0;  //!< misses per frame run
  std::string worst_stage;
  int64_t first_wall_ns = 0, last_wall_ns = 0;
  std::vector<uint32_t> spark;  //!< misses per bin across the kiosk's span
  uint64_t health_events = 0;
  bool identity_from_records = false;
};
FleetRow fleetRow(const ReportBuilder& b, const std::string& name, const std::string& href);
//! Rows are sorted worst first (miss rate, then misses) by the renderer.
std::string renderFleetHtml(std::vector<FleetRow> rows, const std::string& title);

//! Streams `path` through `scanner` in LogScanner::kChunkBytes reads. `progress` (optional) is called
//! after each chunk with the bytes read so far and the file's size. IoError with strerror in `why`.
Status streamLogFile(const char* path, LogScanner& scanner, void (*progress)(void* ctx, uint64_t done, uint64_t total),
                     void* ctx, std::string* why);

}  // namespace fw::log
