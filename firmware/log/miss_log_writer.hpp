// The deadline-miss log's writer: the RT thread hands it records through a lock-free ring (push() never
// blocks; a full ring counts a drop), and the logger thread (low priority) encodes and appends them, one
// write() per record, to a file with a size cap and rotation (FILE -> FILE.1 -> ... -> FILE.keep). It adds
// what the RT thread should not read itself: wall-clock time, CPU temperature and load average. Every
// `journal_interval` it sends one aggregated summary to the journal (when something new happened), never
// a line per miss.
//
// Identity and health events (event records, miss_log.hpp): a start record when the log is opened, an
// identity record at the head of every rotated-in file and each wall-clock hour, a stop record at a clean
// stop, and the health events the board's sampler reports (watchdog kicks withheld, camera lost and back),
// each carrying the firmware version, the kiosk's serial and the configuration hash.
//
// Opening an existing log keeps it: a valid header of this version with the same stage table is appended
// to (after cutting an incomplete record left by a crash), anything else is rotated away first.
#pragma once

#include <atomic>
#include <climits>
#include <cstddef>
#include <cstdint>
#include <thread>

#include "firmware/base/spsc_ring.hpp"
#include "firmware/base/status.hpp"
#include "firmware/log/miss_log.hpp"
#include "rt_pipeline/exec/executive.hpp"

namespace fw::log {

//! Where the aggregated summaries go (the journal on the kiosk; a fake in tests).
class SummarySink {
 public:
  virtual ~SummarySink() = default;
  struct Summary {
    uint64_t new_records = 0, total_records = 0;
    uint64_t new_misses = 0, total_misses = 0;
    uint64_t dropped = 0;              //!< ring drops so far
    const char* worst_stage = "none";  //!< the stage blamed most in the new records
    uint32_t worst_stage_count = 0;
    uint32_t worst_frame_us = 0;  //!< the slowest new frame
  };
  //! Returns false when the summary could not be delivered (counted by the writer).
  virtual bool send(const Summary& s) = 0;
};

//! sd_journal_send with MESSAGE_ID kMissSummaryMessageId, PRIORITY warning (notice when no misses).
class JournalSummarySink final : public SummarySink {
 public:
  bool send(const Summary& s) override;
};
//! The journal message id of the summaries (journalctl MESSAGE_ID=...).
inline constexpr const char* kMissSummaryMessageId = "9c2f0e5b8a4d4c71b3e61f0d2a7b5c38";

//! Cumulative counters the logger thread samples on every pass (the board's atomics: never the RT thread's
//! plain counters). A rise becomes an event record.
struct HealthSample {
  uint64_t frames = 0;          //!< executive frames run so far
  uint64_t kicks_withheld = 0;  //!< supervisor checks that withheld the watchdog kicks
  uint64_t camera_lost = 0;     //!< ToF camera disconnects
  uint64_t camera_back = 0;     //!< ToF camera reconnects
};

//! The firmware's version (the build's BR_FIRMWARE_VERSION, from the CMake project version).
const char* firmwareVersion();
//! The kiosk's serial: the device tree's serial-number, else the first 16 characters of /etc/machine-id,
//! else "unknown". Written into `out` (NUL-terminated).
void systemSerial(char* out, size_t cap);

struct WriterConfig {
  const char* path = "backreach-deadline.log";
  uint64_t max_bytes = cfg::kMissLogMaxBytes;  //!< a file is rotated before it would exceed this
  uint32_t keep_files = cfg::kMissLogKeepFiles;
  bool sync_each_record = false;                 //!< fdatasync after each record (power-cut hardening)
  int64_t journal_interval_ns = 60'000'000'000;  //!< at most one summary per interval
  SummarySink* summary = nullptr;                //!< null: no summaries
  const char* thermal_path = "/sys/class/thermal/thermal_zone0/temp";
  const char* loadavg_path = "/proc/loadavg";
  //! Called on the logger thread on every pass (its health heartbeat); null: none.
  void (*heartbeat)(void* ctx) = nullptr;
  void* heartbeat_ctx = nullptr;
  // Identity (event records): null serial: systemSerial(); null version: firmwareVersion().
  bool identity_records = true;  //!< start, hourly, stop and health event records
  const char* kiosk_serial = nullptr;
  const char* firmware_version = nullptr;
  uint64_t config_hash = 0;           //!< of the effective configuration (0: unknown)
  bool after_watchdog_reset = false;  //!< the previous boot ended in a watchdog reset (start record flag)
  //! Sampled on the logger thread on every pass; null: no health events.
  void (*health)(void* ctx, HealthSample* out) = nullptr;
  void* health_ctx = nullptr;
};

struct WriterCounters {
  uint64_t written = 0;
  uint64_t write_errors = 0;
  uint64_t rotations = 0;
  uint64_t summaries = 0;
  uint64_t summary_errors = 0;
  uint64_t repaired_bytes = 0;  //!< an incomplete trailing record cut from an existing file at open
  uint64_t events = 0;          //!< event records written (identity and health)
};

class MissLogWriter final : public rt::exec::RecordSink {
 public:
  MissLogWriter() = default;
  ~MissLogWriter() override;
  MissLogWriter(const MissLogWriter&) = delete;
  MissLogWriter& operator=(const MissLogWriter&) = delete;

  //! Opens (or creates) the log for the executive's stage table. IoError with errno kept in lastErrno().
  fw::Status open(const WriterConfig& config, const rt::exec::Executive& exec);
  //! RT side: never blocks or allocates; false when the ring is full (counted in dropped()).
  bool push(const rt::exec::FrameRecord& r) override { return ring_.push(r); }

  //! Starts the logger thread (it drains every `poll_ns`).
  fw::Status start(int64_t poll_ns = 20'000'000);
  //! Stops the thread after draining the ring, and closes the file.
  void stop();
  //! Writes everything queued now (the logger thread's work; tests call it directly). Returns records written.
  uint32_t drain();
  //! Sends a summary now if the interval has passed and something new happened (the logger thread calls it).
  void maybeSummarise(int64_t now_ns, bool force = false);
  //! Writes an identity record when the wall-clock hour of `wall_ns` differs from the last one written,
  //! and event records for the health sampler's rises (the logger thread calls it; tests call it).
  //! `flush`: kicks withheld held back by the once-a-second limit are written now (at a stop).
  void maybeIdentity(int64_t wall_ns, bool flush = false);

  uint64_t dropped() const { return ring_.drops(); }
  const WriterCounters& counters() const { return counters_; }
  int lastErrno() const { return last_errno_; }
  const char* path() const { return config_.path; }

 private:
  fw::Status openFile();
  fw::Status rotate();
  void writeRecord(const rt::exec::FrameRecord& r);
  void sampleSystem(int64_t now_ns);
  void writeEvent(uint8_t kind, uint32_t count, uint8_t flags, int64_t wall_ns);
  //! Builds the event record (the writer's identity and counts so far) and appends it, with no rotation.
  void appendEvent(uint8_t kind, uint32_t count, uint8_t flags, int64_t wall_ns);
  bool append(const uint8_t* rec);

  WriterConfig config_{};
  LogHeader header_{};
  int fd_ = -1;
  uint64_t file_bytes_ = 0;
  int last_errno_ = 0;
  WriterCounters counters_{};
  fw::SpscRing<rt::exec::FrameRecord, cfg::kMissRingRecords> ring_;
  int16_t temp_dc_ = -32768;
  uint16_t load_x100_ = 0xffff;
  int64_t sampled_at_ns_ = -1;
  // Summary accounting since the last summary.
  int64_t last_summary_ns_ = 0;
  uint64_t total_records_ = 0, total_misses_ = 0;
  uint64_t new_records_ = 0, new_misses_ = 0;
  uint32_t new_worst_us_ = 0;
  std::array<uint32_t, kMaxStages + 1> new_blame_{};
  // Identity.
  std::array<char, kIdentityBytes> serial_{};
  std::array<char, kIdentityBytes> firmware_{};
  bool started_ = false;
  int64_t identity_hour_ = INT64_MIN;
  HealthSample health_{};
  uint64_t kicks_pending_ = 0;
  int64_t kicks_written_ns_ = INT64_MIN;
  uint64_t last_frame_ = 0;
  std::thread thread_;
  std::atomic<bool> running_{false};
};

}  // namespace fw::log
