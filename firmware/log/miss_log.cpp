#include "firmware/log/miss_log.hpp"

#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <cstring>

namespace fw::log {
namespace {

constexpr char kHeaderMagic[8] = {'B', 'R', 'D', 'L', 'O', 'G', '1', '\0'};

uint32_t crc(const uint8_t* p, uint32_t n) { return static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), p, n)); }

template <typename T>
void put(uint8_t* p, T v) {
  using U = std::make_unsigned_t<T>;
  U u = static_cast<U>(v);
  for (uint32_t i = 0; i < sizeof(T); ++i) p[i] = static_cast<uint8_t>(u >> (8 * i));
}
template <typename T>
T get(const uint8_t* p) {
  using U = std::make_unsigned_t<T>;
  U u = 0;
  for (uint32_t i = 0; i < sizeof(T); ++i) u = static_cast<U>(u | (static_cast<U>(p[i]) << (8 * i)));
  return static_cast<T>(u);
}

}  // namespace

void encodeHeader(const LogHeader& h, uint8_t out[kHeaderSize]) {
  std::memset(out, 0, kHeaderSize);
  std::memcpy(out, kHeaderMagic, 8);
  put<uint16_t>(out + 8, h.version);
  put<uint16_t>(out + 10, kHeaderSize);
  put<uint16_t>(out + 12, kRecordSize);
  put<uint16_t>(out + 14, h.stage_count);
  put<int64_t>(out + 16, h.created_wall_ns);
  put<int64_t>(out + 24, h.period_ns);
  for (uint32_t i = 0; i < kMaxStages; ++i) put<uint32_t>(out + 32 + 4 * i, h.budget_us[i]);
  for (uint32_t i = 0; i < kMaxStages; ++i) {
    uint8_t* n = out + 88 + kStageNameBytes * i;
    std::memcpy(n, h.names[i].data(), kStageNameBytes);
    n[kStageNameBytes - 1] = 0;
  }
  put<uint32_t>(out + 316, crc(out, 316));
}

bool decodeHeader(const uint8_t in[kHeaderSize], LogHeader& h) {
  if (std::memcmp(in, kHeaderMagic, 8) != 0) return false;
  if (get<uint16_t>(in + 10) != kHeaderSize || get<uint16_t>(in + 12) != kRecordSize) return false;
  if (get<uint32_t>(in + 316) != crc(in, 316)) return false;
  h.version = get<uint16_t>(in + 8);
  h.stage_count = get<uint16_t>(in + 14);
  if (h.stage_count > kMaxStages) return false;
  h.created_wall_ns = get<int64_t>(in + 16);
  h.period_ns = get<int64_t>(in + 24);
  for (uint32_t i = 0; i < kMaxStages; ++i) h.budget_us[i] = get<uint32_t>(in + 32 + 4 * i);
  for (uint32_t i = 0; i < kMaxStages; ++i) {
    std::memcpy(h.names[i].data(), in + 88 + kStageNameBytes * i, kStageNameBytes);
    h.names[i][kStageNameBytes - 1] = 0;
  }
  return true;
}

void encodeRecord(const MissRecord& r, uint8_t out[kRecordSize]) {
  std::memset(out, 0, kRecordSize);
  // Version 3 only where its budget field is free (the fourteenth stage unused) and there is a budget:
  // every other record stays version 2, byte for byte.
  const bool v3 = r.point_budget != 0 && r.stage_count < kMaxStages;
  put<uint32_t>(out + 0, kRecordMagic);
  put<uint16_t>(out + 4, v3 ? 3 : 2);
  put<uint16_t>(out + 6, kRecordSize);
  put<uint64_t>(out + 8, r.frame);
  put<int64_t>(out + 16, r.t_release_ns);
  put<int64_t>(out + 24, r.t_end_ns);
  put<int64_t>(out + 32, r.t_wall_ns);
  out[40] = r.flags;
  out[41] = r.blamed;
  out[42] = r.stage_count;
  out[43] = r.faulted;
  put<int32_t>(out + 44, r.wake_us);
  put<int32_t>(out + 48, r.sensor_age_us);
  put<int32_t>(out + 52, r.latency_us);
  put<uint16_t>(out + 56, r.skipped_periods);
  put<int16_t>(out + 58, r.cpu_temp_dc);
  put<uint16_t>(out + 60, r.load_x100);
  put<uint16_t>(out + 62, r.dropped_before);
  for (uint32_t i = 0; i < kMaxStages; ++i) put<uint32_t>(out + 64 + 4 * i, r.stage_us[i]);
  if (v3) put<uint32_t>(out + 64 + 4 * (kMaxStages - 1), r.point_budget);
  put<uint32_t>(out + 120, r.period_us);
  put<uint32_t>(out + 124, crc(out, 124));
}

bool decodeRecord(const uint8_t in[kRecordSize], MissRecord& r) {
  const uint16_t version = get<uint16_t>(in + 4);
  if (get<uint32_t>(in) != kRecordMagic || (version < 1 || version > 3) || get<uint16_t>(in + 6) != kRecordSize)
    return false;
  if (get<uint32_t>(in + 124) != crc(in, 124)) return false;
  r.frame = get<uint64_t>(in + 8);
  r.t_release_ns = get<int64_t>(in + 16);
  r.t_end_ns = get<int64_t>(in + 24);
  r.t_wall_ns = get<int64_t>(in + 32);
  r.flags = in[40];
  r.blamed = in[41];
  r.stage_count = in[42];
  r.faulted = version >= 2 ? in[43] : kNoStage;  // version 1: a reserved byte
  if (r.stage_count > kMaxStages || (version == 3 && r.stage_count >= kMaxStages)) return false;
  r.wake_us = get<int32_t>(in + 44);
  r.sensor_age_us = get<int32_t>(in + 48);
  r.latency_us = get<int32_t>(in + 52);
  r.skipped_periods = get<uint16_t>(in + 56);
  r.cpu_temp_dc = get<int16_t>(in + 58);
  r.load_x100 = get<uint16_t>(in + 60);
  r.dropped_before = get<uint16_t>(in + 62);
  for (uint32_t i = 0; i < kMaxStages; ++i) r.stage_us[i] = get<uint32_t>(in + 64 + 4 * i);
  r.point_budget = 0;
  if (version == 3) {
    r.point_budget = r.stage_us[kMaxStages - 1];
    r.stage_us[kMaxStages - 1] = 0;
  }
  r.period_us = get<uint32_t>(in + 120);
  return true;
}

bool plausible(const MissRecord& r) {
  if (r.t_release_ns < 0 || r.t_end_ns < r.t_release_ns) return false;
  // Both are non-negative here, so the difference cannot overflow.
  if (r.t_end_ns - r.t_release_ns > kMaxPlausibleFrameNs) return false;
  if (r.blamed != kNoStage && r.blamed >= r.stage_count) return false;
  if (r.faulted != kNoStage && r.faulted >= r.stage_count) return false;
  return true;
}

const char* eventKindName(uint8_t kind) {
  switch (kind) {
    case EventRecord::kStart: return "start";
    case EventRecord::kHourly: return "identity";
    case EventRecord::kKicksWithheld: return "watchdog kicks withheld";
    case EventRecord::kCameraLost: return "camera lost";
    case EventRecord::kCameraBack: return "camera back";
    case EventRecord::kStop: return "stop";
    default: return "unknown event";
  }
}

void encodeEvent(const EventRecord& e, uint8_t out[kRecordSize]) {
  std::memset(out, 0, kRecordSize);
  put<uint32_t>(out + 0, kEventMagic);
  put<uint16_t>(out + 4, 1);
  put<uint16_t>(out + 6, kRecordSize);
  out[8] = e.kind;
  out[9] = e.flags;
  put<uint32_t>(out + 12, e.count);
  put<int64_t>(out + 16, e.t_wall_ns);
  put<int64_t>(out + 24, e.t_mono_ns);
  put<uint64_t>(out + 32, e.frames);
  put<uint64_t>(out + 40, e.misses);
  put<uint64_t>(out + 48, e.config_hash);
  std::memcpy(out + 56, e.firmware.data(), kIdentityBytes);
  out[56 + kIdentityBytes - 1] = 0;
  std::memcpy(out + 80, e.serial.data(), kIdentityBytes);
  out[80 + kIdentityBytes - 1] = 0;
  put<uint32_t>(out + 124, crc(out, 124));
}

bool decodeEvent(const uint8_t in[kRecordSize], EventRecord& e) {
  if (get<uint32_t>(in) != kEventMagic || get<uint16_t>(in + 4) != 1 || get<uint16_t>(in + 6) != kRecordSize)
    return false;
  if (get<uint32_t>(in + 124) != crc(in, 124)) return false;
  e.kind = in[8];
  e.flags = in[9];
  e.count = get<uint32_t>(in + 12);
  e.t_wall_ns = get<int64_t>(in + 16);
  e.t_mono_ns = get<int64_t>(in + 24);
  e.frames = get<uint64_t>(in + 32);
  e.misses = get<uint64_t>(in + 40);
  e.config_hash = get<uint64_t>(in + 48);
  std::memcpy(e.firmware.data(), in + 56, kIdentityBytes);
  e.firmware[kIdentityBytes - 1] = 0;
  std::memcpy(e.serial.data(), in + 80, kIdentityBytes);
  e.serial[kIdentityBytes - 1] = 0;
  return true;
}

LogScanner::LogScanner(LogVisitor& v) : v_(v) { buf_.resize(kChunkBytes + kRecordSize); }

void LogScanner::problem(const char* msg) {
  if (problems_.size() < kMaxProblems) problems_.emplace_back(msg);
  else ++problems_left_out_;
}

void LogScanner::closeBadRun(uint64_t end) {
  if (bad_since_ == UINT64_MAX) return;
  const uint64_t n = end - bad_since_;
  skipped_bytes_ += n;
  bad_records_ += (n + kRecordSize - 1) / kRecordSize;
  char msg[160];
  std::snprintf(msg, sizeof msg, "bytes %llu..%llu unreadable (%llu bytes): skipped",
                static_cast<unsigned long long>(bad_since_), static_cast<unsigned long long>(end),
                static_cast<unsigned long long>(n));
  problem(msg);
  bad_since_ = UINT64_MAX;
}

void LogScanner::feed(const uint8_t* p, size_t n) {
  while (n > 0 && !finished_) {
    const size_t k = std::min(n, buf_.size() - len_);
    std::memcpy(buf_.data() + len_, p, k);
    len_ += k;
    p += k;
    n -= k;
    process(false);
  }
}

void LogScanner::process(bool at_end) {
  if (!header_done_) {
    if (len_ >= kHeaderSize) {
      header_ok_ = decodeHeader(buf_.data(), header_);
      if (header_ok_) {
        pos_ = kHeaderSize;
        v_.onHeader(header_);
      } else {
        problem("header missing or corrupt: stage names unknown");
        pos_ = 0;  // without a header the records may still be whole: scan from the start
      }
      header_done_ = true;
    } else if (at_end) {
      problem("file shorter than its header: no header");
      header_done_ = true;
      pos_ = 0;
    } else {
      return;  // the header is not all here yet
    }
  }
  while (len_ - pos_ >= kRecordSize) {
    const uint8_t* at = buf_.data() + pos_;
    const uint32_t magic = get<uint32_t>(at);
    bool ok = false;
    if (magic == kRecordMagic) {
      MissRecord r;
      ok = decodeRecord(at, r);
      if (ok) {
        closeBadRun(base_ + pos_);
        if (plausible(r)) {
          ++records_;
          v_.onRecord(r);
        } else {
          ++impossible_records_;
          char msg[160];
          std::snprintf(msg, sizeof msg,
                        "record at byte %llu (frame %llu) has impossible times or stage: counted as damaged",
                        static_cast<unsigned long long>(base_ + pos_), static_cast<unsigned long long>(r.frame));
          problem(msg);
        }
      }
    } else if (magic == kEventMagic) {
      EventRecord e;
      ok = decodeEvent(at, e);
      if (ok) {
        closeBadRun(base_ + pos_);
        ++events_;
        v_.onEvent(e);
      }
    }
    if (ok) {
      pos_ += kRecordSize;
      continue;
    }
    if (bad_since_ == UINT64_MAX) bad_since_ = base_ + pos_;
    ++pos_;  // resynchronise on the next offset holding a valid record
  }
  if (!at_end && pos_ > 0) {
    std::memmove(buf_.data(), buf_.data() + pos_, len_ - pos_);
    base_ += pos_;
    len_ -= pos_;
    pos_ = 0;
  }
}

void LogScanner::finish() {
  if (finished_) return;
  process(true);
  finished_ = true;
  const uint64_t size = base_ + len_;
  uint64_t off = base_ + pos_;
  if (bad_since_ != UINT64_MAX) {
    // The unreadable run reaches the end: the last kRecordSize-1 bytes may be a record cut mid-write.
    const uint64_t tail_start = size - (size - bad_since_) % kRecordSize;
    if (tail_start > bad_since_) closeBadRun(tail_start);
    else bad_since_ = UINT64_MAX;
    off = tail_start;
  }
  if (off < size) {
    trailing_bytes_ = size - off;
    char msg[160];
    std::snprintf(msg, sizeof msg, "last %llu bytes are an incomplete record (cut or crash mid-write)",
                  static_cast<unsigned long long>(trailing_bytes_));
    problem(msg);
  }
}

LogScan scanLog(std::span<const uint8_t> bytes) {
  struct Collect final : LogVisitor {
    LogScan* s;
    void onRecord(const MissRecord& r) override { s->records.push_back(r); }
    void onEvent(const EventRecord& e) override { s->events.push_back(e); }
  } collect;
  LogScan s;
  collect.s = &s;
  LogScanner sc(collect);
  sc.feed(bytes.data(), bytes.size());
  sc.finish();
  s.header_ok = sc.headerOk();
  if (s.header_ok) s.header = sc.header();
  s.bad_records = sc.badRecords();
  s.impossible_records = sc.impossibleRecords();
  s.skipped_bytes = sc.skippedBytes();
  s.trailing_bytes = sc.trailingBytes();
  s.problems = sc.problems();
  if (sc.problemsLeftOut()) {
    char msg[96];
    std::snprintf(msg, sizeof msg, "... and %llu more problems", static_cast<unsigned long long>(sc.problemsLeftOut()));
    s.problems.emplace_back(msg);
  }
  return s;
}

}  // namespace fw::log
