#include "firmware/log/miss_log.hpp"

#include <zlib.h>

#include <cstdio>
#include <cstring>

namespace fw::log {
namespace {

constexpr char kHeaderMagic[8] = {'B', 'R', 'D', 'L', 'O', 'G', '1', '\0'};

uint32_t crc(const uint8_t* p, uint32_t n) {
  return static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), p, n));
}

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
  put<uint32_t>(out + 0, kRecordMagic);
  put<uint16_t>(out + 4, 1);
  put<uint16_t>(out + 6, kRecordSize);
  put<uint64_t>(out + 8, r.frame);
  put<int64_t>(out + 16, r.t_release_ns);
  put<int64_t>(out + 24, r.t_end_ns);
  put<int64_t>(out + 32, r.t_wall_ns);
  out[40] = r.flags;
  out[41] = r.blamed;
  out[42] = r.stage_count;
  put<int32_t>(out + 44, r.wake_us);
  put<int32_t>(out + 48, r.sensor_age_us);
  put<int32_t>(out + 52, r.latency_us);
  put<uint16_t>(out + 56, r.skipped_periods);
  put<int16_t>(out + 58, r.cpu_temp_dc);
  put<uint16_t>(out + 60, r.load_x100);
  put<uint16_t>(out + 62, r.dropped_before);
  for (uint32_t i = 0; i < kMaxStages; ++i) put<uint32_t>(out + 64 + 4 * i, r.stage_us[i]);
  put<uint32_t>(out + 120, r.period_us);
  put<uint32_t>(out + 124, crc(out, 124));
}

bool decodeRecord(const uint8_t in[kRecordSize], MissRecord& r) {
  if (get<uint32_t>(in) != kRecordMagic || get<uint16_t>(in + 4) != 1 || get<uint16_t>(in + 6) != kRecordSize)
    return false;
  if (get<uint32_t>(in + 124) != crc(in, 124)) return false;
  r.frame = get<uint64_t>(in + 8);
  r.t_release_ns = get<int64_t>(in + 16);
  r.t_end_ns = get<int64_t>(in + 24);
  r.t_wall_ns = get<int64_t>(in + 32);
  r.flags = in[40];
  r.blamed = in[41];
  r.stage_count = in[42];
  if (r.stage_count > kMaxStages) return false;
  r.wake_us = get<int32_t>(in + 44);
  r.sensor_age_us = get<int32_t>(in + 48);
  r.latency_us = get<int32_t>(in + 52);
  r.skipped_periods = get<uint16_t>(in + 56);
  r.cpu_temp_dc = get<int16_t>(in + 58);
  r.load_x100 = get<uint16_t>(in + 60);
  r.dropped_before = get<uint16_t>(in + 62);
  for (uint32_t i = 0; i < kMaxStages; ++i) r.stage_us[i] = get<uint32_t>(in + 64 + 4 * i);
  r.period_us = get<uint32_t>(in + 120);
  return true;
}

bool plausible(const MissRecord& r) {
  if (r.t_release_ns < 0 || r.t_end_ns < r.t_release_ns) return false;
  // Both are non-negative here, so the difference cannot overflow.
  if (r.t_end_ns - r.t_release_ns > kMaxPlausibleFrameNs) return false;
  if (r.blamed != kNoStage && r.blamed >= r.stage_count) return false;
  return true;
}

LogScan scanLog(std::span<const uint8_t> bytes) {
  LogScan s;
  char msg[160];
  size_t off = 0;
  if (bytes.size() >= kHeaderSize && decodeHeader(bytes.data(), s.header)) {
    s.header_ok = true;
    off = kHeaderSize;
  } else {
    s.problems.emplace_back(bytes.size() < kHeaderSize ? "file shorter than its header: no header"
                                                       : "header missing or corrupt: stage names unknown");
    // Without a header the records may still be whole: scan from the start.
  }
  size_t bad_since = SIZE_MAX;  // start of the current run of unreadable bytes
  auto closeBadRun = [&](size_t end) {
    if (bad_since == SIZE_MAX) return;
    const size_t n = end - bad_since;
    s.skipped_bytes += n;
    s.bad_records += (n + kRecordSize - 1) / kRecordSize;
    std::snprintf(msg, sizeof msg, "bytes %zu..%zu unreadable (%zu bytes): skipped", bad_since, end, n);
    s.problems.emplace_back(msg);
    bad_since = SIZE_MAX;
  };
  while (off + kRecordSize <= bytes.size()) {
    MissRecord r;
    if (decodeRecord(bytes.data() + off, r)) {
      closeBadRun(off);
      if (plausible(r)) {
        s.records.push_back(r);
      } else {
        ++s.impossible_records;
        std::snprintf(msg, sizeof msg, "record at byte %zu (frame %llu) has impossible times or stage: counted as damaged",
                      off, static_cast<unsigned long long>(r.frame));
        s.problems.emplace_back(msg);
      }
      off += kRecordSize;
      continue;
    }
    if (bad_since == SIZE_MAX) bad_since = off;
    ++off;  // resynchronise on the next offset holding a valid record
  }
  if (bad_since != SIZE_MAX) {
    // The unreadable run reaches the end: the last kRecordSize-1 bytes may be a record cut mid-write.
    const size_t tail_start = bytes.size() - (bytes.size() - bad_since) % kRecordSize;
    if (tail_start > bad_since) closeBadRun(tail_start);
    else bad_since = SIZE_MAX;
    off = tail_start;
  }
  if (off < bytes.size()) {
    s.trailing_bytes = bytes.size() - off;
    std::snprintf(msg, sizeof msg, "last %llu bytes are an incomplete record (cut or crash mid-write)",
                  static_cast<unsigned long long>(s.trailing_bytes));
    s.problems.emplace_back(msg);
  }
  return s;
}

}  // namespace fw::log
