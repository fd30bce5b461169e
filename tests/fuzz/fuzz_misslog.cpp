// The deadline-miss log reader (firmware/log/miss_log): every byte is accounted for (header, whole
// records, impossible records, health events, skipped and trailing bytes), every record handed out is plausible and
// re-encodes to a record that decodes the same, and the review of it never overflows.
#include <cstring>
#include <span>

#include "firmware/log/log_review.hpp"
#include "firmware/log/miss_log.hpp"
#include "tests/fuzz/fuzz_target.hpp"

FUZZ_ENTRY(fuzzMissLog) {
  if (size > (1u << 18)) return 0;
  const fw::log::LogScan s = fw::log::scanLog(std::span<const uint8_t>(data, size));
  const uint64_t accounted =
      (s.header_ok ? fw::log::kHeaderSize : 0) +
      (s.records.size() + s.impossible_records + s.events.size()) * uint64_t{fw::log::kRecordSize} + s.skipped_bytes +
      s.trailing_bytes;
  // Bytes before the first record of a headerless file are skipped too: everything adds up exactly.
  FUZZ_CHECK(accounted == size);
  for (const fw::log::MissRecord& r : s.records) {
    FUZZ_CHECK(fw::log::plausible(r));
    FUZZ_CHECK(r.frameTimeUs() >= 0 && r.frameTimeUs() <= fw::log::kMaxPlausibleFrameNs / 1000);
    uint8_t b[fw::log::kRecordSize];
    fw::log::encodeRecord(r, b);
    fw::log::MissRecord back;
    FUZZ_CHECK(fw::log::decodeRecord(b, back));
    uint8_t b2[fw::log::kRecordSize];
    fw::log::encodeRecord(back, b2);
    FUZZ_CHECK(std::memcmp(b, b2, sizeof b) == 0);
  }
  const fw::log::Review rv = fw::log::review({s}, 4);
  FUZZ_CHECK(rv.records == s.records.size());
  FUZZ_CHECK(rv.impossible_records == s.impossible_records);
  FUZZ_CHECK(rv.misses + rv.overruns_only == rv.records);
  return 0;
}
