// The deadline-miss log's file format: a header, then fixed-size records appended one write() at a time,
// each with its own CRC-32 (zlib), so that after a crash or a power cut the file reads back whole up to its
// last complete record. All integers little-endian.
//
//   header (320 bytes): "BRDLOG1\0", version u16 = 1, header size u16 = 320, record size u16 = 128,
//     stage count u16, created (CLOCK_REALTIME ns) i64, frame period ns i64, stage budgets u32 us x 14,
//     stage names 16 bytes (NUL-padded) x 14, reserved u32, CRC-32 of bytes 0..315 u32.
//   record (128 bytes):
//     0 magic u32 "BRDR" | 4 version u16 = 3 or 2 (1 is read too) | 6 size u16 = 128 | 8 frame u64 | 16 release (monotonic ns) i64
//     24 end (monotonic ns) i64 | 32 wall time of the end (CLOCK_REALTIME ns) i64 | 40 flags u8 (1 missed,
//     2 overrun, 4 no sensor frame, 8 a stage returned a fault) | 41 blamed stage u8 (255 none) | 42 stage
//     count u8 | 43 the first stage that returned a fault u8 (255 none; version 1: reserved, read as none)
//     44 wake-up latency us i32 | 48 sensor frame age us i32 | 52 capture-to-publish latency us i32 (-1 none)
//     56 periods skipped u16 | 58 CPU temperature 0.1 C i16 (-32768 unknown) | 60 load average x100 u16
//     (65535 unknown) | 62 records dropped before this one u16 (saturating) | 64 stage times us u32 x 14
//     120 frame period us u32 | 124 CRC-32 of bytes 0..123 u32
//   Version 3 is version 2 with the frame's point budget (the adaptive down-sampling's limit, points) u32
//   at 116 in place of the fourteenth stage time: it is written when the record has a budget and at most
//   13 stages (a version 3 record with 14 stages does not decode); otherwise version 2 (budget unknown, 0).
//
//   event record (128 bytes, version 2 logs; same size, its own magic, same CRC rule): the kiosk's identity
//   and health events, written by the logger thread (never the RT thread):
//     0 magic u32 "BRDE" | 4 version u16 = 1 | 6 size u16 = 128 | 8 kind u8 (1 start, 2 hourly identity,
//     3 watchdog kicks withheld, 4 camera lost, 5 camera back, 6 stop) | 9 flags u8 (start: 1 the previous
//     boot ended in a watchdog reset) | 10 reserved u16 | 12 count u32 (events of this kind since the last
//     such record) | 16 wall time (CLOCK_REALTIME ns) i64 | 24 monotonic ns i64 | 32 executive frames so far
//     u64 | 40 deadline misses so far u64 | 48 configuration hash u64 | 56 firmware version 24 bytes
//     (NUL-padded) | 80 kiosk serial 24 bytes (NUL-padded) | 104 reserved 20 bytes | 124 CRC-32 of 0..123
//   Every file of a version 2 log starts with a start (or, after a rotation, hourly) identity record, and
//   one is written each wall-clock hour, so an hour without any record is an hour the kiosk was off.
//   Version 1 logs (no event records) read the same way, without identity.
//
// A reader checks the header, then walks the records: a record whose magic, size or CRC is wrong is
// counted and skipped, and the reader resynchronises on the next offset that holds a valid record. The
// reader streams (LogScanner: any chunking, bounded memory); scanLog() collects a whole file in memory. A
// whole record whose values are impossible (plausible()) is counted as damaged and left out of the data.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "firmware/config/capacities.hpp"

namespace fw::log {

inline constexpr uint32_t kMaxStages = cfg::kMaxExecStages;
inline constexpr uint32_t kHeaderSize = 320;
inline constexpr uint32_t kRecordSize = 128;
inline constexpr uint32_t kStageNameBytes = 16;
inline constexpr uint32_t kRecordMagic = 0x52445242u;  // "BRDR" little-endian
inline constexpr uint32_t kEventMagic = 0x45445242u;   // "BRDE" little-endian
inline constexpr uint16_t kLogVersion = 2;             //!< what the writer writes (1: no event records)
inline constexpr uint32_t kIdentityBytes = 24;         //!< firmware version and serial fields
inline constexpr uint8_t kNoStage = 0xff;

struct LogHeader {
  uint16_t version = kLogVersion;
  uint16_t stage_count = 0;
  int64_t created_wall_ns = 0;
  int64_t period_ns = 0;
  std::array<uint32_t, kMaxStages> budget_us{};
  std::array<std::array<char, kStageNameBytes>, kMaxStages> names{};  //!< NUL-terminated
};

struct MissRecord {
  static constexpr uint8_t kMissed = 0x01;
  static constexpr uint8_t kOverrun = 0x02;
  static constexpr uint8_t kNoFrame = 0x04;
  static constexpr uint8_t kFault = 0x08;
  uint64_t frame = 0;
  int64_t t_release_ns = 0;
  int64_t t_end_ns = 0;
  int64_t t_wall_ns = 0;
  uint8_t flags = 0;
  uint8_t blamed = kNoStage;
  uint8_t faulted = kNoStage;  //!< the first stage that returned a fault (record version 2)
  uint8_t stage_count = 0;
  int32_t wake_us = 0;
  int32_t sensor_age_us = 0;
  int32_t latency_us = -1;
  uint16_t skipped_periods = 0;
  int16_t cpu_temp_dc = -32768;
  uint16_t load_x100 = 0xffff;
  uint16_t dropped_before = 0;
  std::array<uint32_t, kMaxStages> stage_us{};
  uint32_t period_us = 0;
  uint32_t point_budget = 0;  //!< the frame's point budget (record version 3; 0: unknown)
  //! End minus release in microseconds, saturated at the int64 range (a damaged record's times may be
  //! anything; a record that scanLog accepts is plausible(), so its frame time is a real one).
  int64_t frameTimeUs() const {
    int64_t d = 0;
    if (__builtin_sub_overflow(t_end_ns, t_release_ns, &d)) d = t_end_ns < t_release_ns ? INT64_MIN : INT64_MAX;
    return d / 1000;
  }
};

//! An identity or health-event record (the layout above).
struct EventRecord {
  enum Kind : uint8_t { kStart = 1, kHourly = 2, kKicksWithheld = 3, kCameraLost = 4, kCameraBack = 5, kStop = 6 };
  static constexpr uint8_t kAfterWatchdogReset = 0x01;  //!< start: the previous boot ended in a watchdog reset
  uint8_t kind = kHourly;
  uint8_t flags = 0;
  uint32_t count = 1;
  int64_t t_wall_ns = 0;
  int64_t t_mono_ns = 0;
  uint64_t frames = 0;
  uint64_t misses = 0;
  uint64_t config_hash = 0;
  std::array<char, kIdentityBytes> firmware{};  //!< NUL-terminated
  std::array<char, kIdentityBytes> serial{};    //!< NUL-terminated
};
const char* eventKindName(uint8_t kind);

//! The longest frame a record may plausibly describe: a frame that hung for longer is not something the
//! executive can have recorded (the watchdog would have reset the kiosk long before).
inline constexpr int64_t kMaxPlausibleFrameNs = int64_t{24} * 3600 * 1'000'000'000;

//! False for a record whose CRC holds but whose values cannot have come from the executive: a negative
//! release time, an end before its release or more than kMaxPlausibleFrameNs after it, a blamed stage past
//! its stage count. scanLog counts such records as damaged (`impossible_records`) and keeps them out of
//! the data.
bool plausible(const MissRecord& r);

void encodeHeader(const LogHeader& h, uint8_t out[kHeaderSize]);
//! False when the magic, sizes or CRC are wrong.
bool decodeHeader(const uint8_t in[kHeaderSize], LogHeader& h);
void encodeRecord(const MissRecord& r, uint8_t out[kRecordSize]);
//! False when the magic, version, size or CRC are wrong.
bool decodeRecord(const uint8_t in[kRecordSize], MissRecord& r);
void encodeEvent(const EventRecord& e, uint8_t out[kRecordSize]);
//! False when the magic, version, size or CRC are wrong.
bool decodeEvent(const uint8_t in[kRecordSize], EventRecord& e);

//! What a LogScanner hands out, in file order.
class LogVisitor {
 public:
  virtual ~LogVisitor() = default;
  virtual void onHeader(const LogHeader&) {}
  virtual void onRecord(const MissRecord&) {}
  virtual void onEvent(const EventRecord&) {}
};

//! The streaming reader: feed() the file's bytes in chunks of any size, then finish(). Memory is one
//! fixed buffer (kChunkBytes plus a record) and at most kMaxProblems messages, whatever the file's size.
class LogScanner {
 public:
  static constexpr size_t kChunkBytes = 64 * 1024;
  static constexpr size_t kMaxProblems = 32;
  explicit LogScanner(LogVisitor& v);
  void feed(const uint8_t* p, size_t n);
  void finish();

  bool headerOk() const { return header_ok_; }
  const LogHeader& header() const { return header_; }
  uint64_t records() const { return records_; }
  uint64_t events() const { return events_; }
  uint64_t badRecords() const { return bad_records_; }
  //! Whole records (CRC ok) whose values are impossible (plausible() false): counted, not visited.
  uint64_t impossibleRecords() const { return impossible_records_; }
  uint64_t skippedBytes() const { return skipped_bytes_; }
  uint64_t trailingBytes() const { return trailing_bytes_; }
  uint64_t bytesFed() const { return base_ + len_; }
  //! Human-readable, with byte offsets; the first kMaxProblems, then problemsLeftOut() more.
  const std::vector<std::string>& problems() const { return problems_; }
  uint64_t problemsLeftOut() const { return problems_left_out_; }

 private:
  void problem(const char* msg);
  void process(bool at_end);
  void closeBadRun(uint64_t end);

  LogVisitor& v_;
  std::vector<uint8_t> buf_;  // reserved once
  size_t len_ = 0;            // bytes in buf_
  size_t pos_ = 0;            // next offset to try, in buf_
  uint64_t base_ = 0;         // file offset of buf_[0]
  bool header_done_ = false, header_ok_ = false, finished_ = false;
  LogHeader header_{};
  uint64_t records_ = 0, events_ = 0, bad_records_ = 0, skipped_bytes_ = 0, trailing_bytes_ = 0;
  uint64_t impossible_records_ = 0;
  uint64_t bad_since_ = UINT64_MAX;  // file offset where the current unreadable run began
  std::vector<std::string> problems_;
  uint64_t problems_left_out_ = 0;
};

//! What a reader found in a log file (a maintainer tool's view: it may allocate).
struct LogScan {
  bool header_ok = false;
  LogHeader header{};
  std::vector<MissRecord> records;
  std::vector<EventRecord> events;    //!< identity and health events (version 2 logs)
  uint64_t bad_records = 0;           //!< record-sized spans that failed their checks (corruption)
  uint64_t skipped_bytes = 0;         //!< bytes skipped while resynchronising
  uint64_t trailing_bytes = 0;        //!< an incomplete record at the end (a cut or crash mid-write)
  uint64_t impossible_records = 0;    //!< whole records (CRC ok) with impossible values: not in `records`
  std::vector<std::string> problems;  //!< human-readable, with byte offsets
};
LogScan scanLog(std::span<const uint8_t> bytes);

}  // namespace fw::log
