// The deadline-miss log: record encoding, files cut at every byte offset, corrupted and with inserted
// garbage, the writer's rotation and crash repair, a writer killed with SIGKILL mid-stream, the summary's
// rate limit, and the review's blame and histograms.
#include <gtest/gtest.h>
#include <zlib.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/log/log_review.hpp"
#include "firmware/log/miss_log.hpp"
#include "firmware/log/miss_log_writer.hpp"

namespace {

using fw::log::kHeaderSize;
using fw::log::kRecordSize;
using fw::log::MissRecord;
constexpr int64_t kMs = 1'000'000;

std::string tempDir() {
  char tmpl[] = "/tmp/backreach-misslog-XXXXXX";
  const char* d = mkdtemp(tmpl);
  return d ? d : "/tmp";
}

std::vector<uint8_t> readAll(const std::string& path) {
  std::vector<uint8_t> out;
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return out;
  uint8_t buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out.insert(out.end(), buf, buf + n);
  std::fclose(f);
  return out;
}

MissRecord sample(uint64_t frame) {
  MissRecord r;
  r.frame = frame;
  r.t_release_ns = int64_t(frame) * 45 * kMs;
  r.t_end_ns = r.t_release_ns + 50 * kMs;
  r.t_wall_ns = 1'800'000'000'000'000'000 + int64_t(frame) * 45 * kMs;
  r.flags = MissRecord::kMissed | MissRecord::kOverrun;
  r.blamed = 2;
  r.stage_count = 5;
  r.wake_us = 80;
  r.sensor_age_us = 1200;
  r.latency_us = 51'000;
  r.skipped_periods = 1;
  r.cpu_temp_dc = 523;
  r.load_x100 = 117;
  r.dropped_before = 0;
  for (uint32_t i = 0; i < 5; ++i) r.stage_us[i] = 1000 * (i + 1);
  r.stage_us[2] = 40'000;
  r.period_us = 45'000;
  return r;
}

// A file image: header with 5 named stages, then n records.
std::vector<uint8_t> image(uint32_t n) {
  fw::log::LogHeader h;
  h.stage_count = 5;
  h.period_ns = 45 * kMs;
  const char* names[] = {"acquire", "pixels", "knn", "outliers", "cluster"};
  for (int i = 0; i < 5; ++i) {
    std::snprintf(h.names[static_cast<size_t>(i)].data(), fw::log::kStageNameBytes, "%s", names[i]);
    h.budget_us[static_cast<size_t>(i)] = 2000;
  }
  std::vector<uint8_t> out(kHeaderSize + size_t{n} * kRecordSize);
  fw::log::encodeHeader(h, out.data());
  for (uint32_t i = 0; i < n; ++i) fw::log::encodeRecord(sample(i), out.data() + kHeaderSize + size_t{i} * kRecordSize);
  return out;
}

TEST(MissLog, AStageFaultRoundTripsAndAVersion1RecordReadsAsNone) {
  uint8_t buf[kRecordSize];
  MissRecord a = sample(12);
  a.flags |= MissRecord::kFault;
  a.faulted = 1;
  fw::log::encodeRecord(a, buf);
  MissRecord b;
  ASSERT_TRUE(fw::log::decodeRecord(buf, b));
  EXPECT_EQ(b.faulted, 1);
  EXPECT_TRUE(b.flags & MissRecord::kFault);
  // The same bytes as a version 1 writer left them: byte 43 reserved (0), version 1, its own CRC. The
  // reader takes it, with no faulted stage (0 would otherwise read as the first stage).
  buf[4] = 1;
  buf[5] = 0;
  buf[43] = 0;
  const uint32_t c = static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), buf, 124));
  std::memcpy(buf + 124, &c, 4);  // little-endian hosts and targets (x86-64, aarch64)
  ASSERT_TRUE(fw::log::decodeRecord(buf, b));
  EXPECT_EQ(b.faulted, fw::log::kNoStage);
  EXPECT_EQ(b.frame, 12u);
  // A faulted stage beyond the record's stages is impossible.
  a.faulted = static_cast<uint8_t>(a.stage_count);
  fw::log::encodeRecord(a, buf);
  ASSERT_TRUE(fw::log::decodeRecord(buf, b));
  EXPECT_FALSE(fw::log::plausible(b));
}

TEST(MissLog, ThePointBudgetRoundTripsInVersion3AndOlderRecordsReadAsUnknown) {
  uint8_t buf[kRecordSize];
  MissRecord a = sample(5);
  a.point_budget = 4'321;
  fw::log::encodeRecord(a, buf);
  EXPECT_EQ(buf[4], 3) << "version 3: a record with a point budget";
  MissRecord b;
  ASSERT_TRUE(fw::log::decodeRecord(buf, b));
  EXPECT_EQ(b.point_budget, 4'321u);
  EXPECT_EQ(b.stage_us, a.stage_us) << "the stages before the fourteenth are untouched";
  // Without a budget the record is version 2, byte for byte what an older writer wrote.
  a.point_budget = 0;
  fw::log::encodeRecord(a, buf);
  EXPECT_EQ(buf[4], 2);
  ASSERT_TRUE(fw::log::decodeRecord(buf, b));
  EXPECT_EQ(b.point_budget, 0u);
  // A version 2 record of 14 stages keeps its fourteenth stage time (nothing is read as a budget).
  a.stage_count = fw::log::kMaxStages;
  a.stage_us[fw::log::kMaxStages - 1] = 777;
  a.point_budget = 5'000;  // no room: written as version 2, the budget is lost, never misread
  fw::log::encodeRecord(a, buf);
  EXPECT_EQ(buf[4], 2);
  ASSERT_TRUE(fw::log::decodeRecord(buf, b));
  EXPECT_EQ(b.stage_us[fw::log::kMaxStages - 1], 777u);
  EXPECT_EQ(b.point_budget, 0u);
  // A version 3 record claiming 14 stages does not decode.
  buf[4] = 3;
  const uint32_t c = static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), buf, 124));
  std::memcpy(buf + 124, &c, 4);
  EXPECT_FALSE(fw::log::decodeRecord(buf, b));
}

TEST(MissLog, RecordsRoundTripBitForBit) {
  uint8_t buf[kRecordSize];
  const MissRecord a = sample(77);
  fw::log::encodeRecord(a, buf);
  MissRecord b;
  ASSERT_TRUE(fw::log::decodeRecord(buf, b));
  EXPECT_EQ(b.frame, 77u);
  EXPECT_EQ(b.t_end_ns, a.t_end_ns);
  EXPECT_EQ(b.t_wall_ns, a.t_wall_ns);
  EXPECT_EQ(b.blamed, 2);
  EXPECT_EQ(b.cpu_temp_dc, 523);
  EXPECT_EQ(b.stage_us, a.stage_us);
  EXPECT_EQ(b.latency_us, 51'000);
  for (uint32_t i = 0; i < kRecordSize; ++i) {  // any single flipped bit is caught
    uint8_t c[kRecordSize];
    std::memcpy(c, buf, kRecordSize);
    c[i] ^= 0x10;
    EXPECT_FALSE(fw::log::decodeRecord(c, b)) << "byte " << i;
  }
}

TEST(MissLog, CutAtEveryByteOffsetReadsBackEveryWholeRecord) {
  const std::vector<uint8_t> full = image(6);
  for (size_t cut = 0; cut <= full.size(); ++cut) {
    const fw::log::LogScan s = fw::log::scanLog({full.data(), cut});
    if (cut < kHeaderSize) {
      EXPECT_FALSE(s.header_ok) << cut;
      EXPECT_TRUE(s.records.empty()) << cut;
      EXPECT_FALSE(s.problems.empty()) << cut;
      continue;
    }
    const size_t whole = (cut - kHeaderSize) / kRecordSize;
    ASSERT_TRUE(s.header_ok) << cut;
    ASSERT_EQ(s.records.size(), whole) << "cut at " << cut;
    for (size_t i = 0; i < whole; ++i) EXPECT_EQ(s.records[i].frame, i);
    EXPECT_EQ(s.bad_records, 0u) << cut;
    EXPECT_EQ(s.trailing_bytes, (cut - kHeaderSize) % kRecordSize) << cut;
    EXPECT_EQ(s.problems.empty(), s.trailing_bytes == 0) << cut;
  }
}

TEST(MissLog, CorruptRecordsAreSkippedAndTheRestRead) {
  std::vector<uint8_t> f = image(10);
  f[kHeaderSize + 3 * kRecordSize + 50] ^= 0xff;  // record 3's body
  f[kHeaderSize + 7 * kRecordSize + 0] ^= 0x01;   // record 7's magic
  fw::log::LogScan s = fw::log::scanLog(f);
  ASSERT_EQ(s.records.size(), 8u);
  EXPECT_EQ(s.bad_records, 2u);
  EXPECT_EQ(s.skipped_bytes, 2u * kRecordSize);
  std::vector<uint64_t> frames;
  for (const auto& r : s.records) frames.push_back(r.frame);
  EXPECT_EQ(frames, (std::vector<uint64_t>{0, 1, 2, 4, 5, 6, 8, 9}));

  // Garbage inserted between records: the reader resynchronises on the next valid record.
  std::vector<uint8_t> g = image(4);
  const uint8_t junk[37] = {0x42, 0x52, 0x44, 0x52, 1, 0, 128, 0};  // even a fake magic and size
  g.insert(g.begin() + kHeaderSize + 2 * kRecordSize, junk, junk + sizeof junk);
  s = fw::log::scanLog(g);
  ASSERT_EQ(s.records.size(), 4u);
  EXPECT_EQ(s.skipped_bytes, sizeof junk);
  EXPECT_EQ(s.records[2].frame, 2u);

  // A damaged header: records are still read; the problem is reported.
  std::vector<uint8_t> h = image(3);
  h[20] ^= 0xff;
  s = fw::log::scanLog(h);
  EXPECT_FALSE(s.header_ok);
  EXPECT_EQ(s.records.size(), 3u);
  EXPECT_FALSE(s.problems.empty());

  // Pure noise: nothing read, nothing crashes.
  std::vector<uint8_t> noise(5000);
  uint32_t x = 12345;
  for (auto& b : noise) b = static_cast<uint8_t>((x = x * 1664525u + 1013904223u) >> 24);
  s = fw::log::scanLog(noise);
  EXPECT_TRUE(s.records.empty());
  EXPECT_GT(s.skipped_bytes + s.trailing_bytes, 4000u);
}

// A one-stage executive whose stage costs what the test says, on a manual clock.
struct OneStage {
  drv::ManualClock clock{5'000 * kMs};
  int64_t cost = kMs;
  rt::exec::Executive exec{rt::exec::ExecutiveConfig{}, clock};
  static fw::Status run(void* ctx, rt::exec::FrameContext& fc) {
    auto* o = static_cast<OneStage*>(ctx);
    o->clock.advanceNs(o->cost);
    fc.have_frame = true;
    fc.t_capture_ns = fc.t_release_ns;
    return fw::Status::Ok;
  }
  OneStage() { exec.addStage("work", 2 * kMs, &OneStage::run, this); }
};

TEST(MissLogWriter, WritesRotatesAndRepairsACrashTail) {
  const std::string dir = tempDir();
  const std::string path = dir + "/deadline.log";
  OneStage o;
  o.cost = 3 * kMs;  // every frame overruns its 2 ms budget: one record per frame
  fw::log::WriterConfig wc;
  wc.path = path.c_str();
  wc.max_bytes = kHeaderSize + 10 * kRecordSize;  // ten records per file
  wc.keep_files = 2;
  wc.identity_records = false;  // (identity records take their room too: MissLogWriter.IdentityRecords)
  wc.thermal_path = "";         // unknown on purpose
  {
    fw::log::MissLogWriter w;
    ASSERT_EQ(w.open(wc, o.exec), fw::Status::Ok);
    o.exec.setSink(&w);
    o.exec.run(25);
    EXPECT_EQ(w.drain(), 25u);
    EXPECT_EQ(w.counters().written, 25u);
    EXPECT_EQ(w.counters().rotations, 2u);
    w.stop();
  }
  // 25 records: .2 has 0-9, .1 has 10-19, the live file 20-24.
  const auto live = fw::log::scanLog(readAll(path));
  const auto one = fw::log::scanLog(readAll(path + ".1"));
  const auto two = fw::log::scanLog(readAll(path + ".2"));
  ASSERT_TRUE(live.header_ok);
  ASSERT_EQ(live.records.size(), 5u);
  ASSERT_EQ(one.records.size(), 10u);
  ASSERT_EQ(two.records.size(), 10u);
  EXPECT_EQ(two.records.front().frame, 0u);
  EXPECT_EQ(one.records.front().frame, 10u);
  EXPECT_EQ(live.records.front().frame, 20u);
  EXPECT_STREQ(live.header.names[0].data(), "work");
  EXPECT_EQ(live.header.budget_us[0], 2000u);
  EXPECT_EQ(live.records[0].stage_us[0], 3000u);
  EXPECT_EQ(live.records[0].blamed, 0);
  EXPECT_EQ(live.records[0].cpu_temp_dc, -32768);

  // A crash mid-write leaves half a record; reopening cuts it and appends after the last whole one.
  {
    FILE* f = std::fopen(path.c_str(), "ab");
    ASSERT_NE(f, nullptr);
    const uint8_t half[60] = {0x42, 0x52, 0x44, 0x52};
    std::fwrite(half, 1, sizeof half, f);
    std::fclose(f);
  }
  {
    fw::log::MissLogWriter w;
    ASSERT_EQ(w.open(wc, o.exec), fw::Status::Ok);
    EXPECT_EQ(w.counters().repaired_bytes, 60u);
    o.exec.setSink(&w);
    o.exec.run(2);
    w.stop();
  }
  const auto after = fw::log::scanLog(readAll(path));
  EXPECT_EQ(after.records.size(), 7u);
  EXPECT_EQ(after.trailing_bytes, 0u);
  EXPECT_EQ(after.bad_records, 0u);
  EXPECT_EQ(after.records.back().frame, 26u);
}

TEST(MissLogWriter, UnwritablePathIsAClearError) {
  OneStage o;
  fw::log::WriterConfig wc;
  wc.path = "/nonexistent-dir/deadline.log";
  fw::log::MissLogWriter w;
  EXPECT_EQ(w.open(wc, o.exec), fw::Status::IoError);
  EXPECT_NE(w.lastErrno(), 0);
  wc.path = "";
  EXPECT_EQ(w.open(wc, o.exec), fw::Status::InvalidArg);
}

// A child process writes records as fast as it can (its logger thread running) and is killed with SIGKILL;
// the file it leaves reads back whole up to its last complete record.
TEST(MissLogWriter, SurvivesKill9MidStream) {
  const std::string dir = tempDir();
  const std::string path = dir + "/killed.log";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    OneStage o;
    o.cost = 3 * kMs;
    rt::exec::ExecutiveConfig ec;
    fw::log::WriterConfig wc;
    wc.path = path.c_str();
    wc.thermal_path = "";
    fw::log::MissLogWriter w;
    if (w.open(wc, o.exec) != fw::Status::Ok) _exit(3);
    if (w.start(100'000) != fw::Status::Ok) _exit(4);
    o.exec.setSink(&w);
    for (;;) {  // until killed
      o.exec.run(8);
      usleep(200);
    }
  }
  // Let it write for a while, then kill it without warning.
  for (int i = 0; i < 400; ++i) {
    usleep(5000);
    if (readAll(path).size() > kHeaderSize + 200 * kRecordSize) break;
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the writer exited by itself: " << status;
  const std::vector<uint8_t> bytes = readAll(path);
  const auto s = fw::log::scanLog(bytes);
  ASSERT_TRUE(s.header_ok);
  ASSERT_GT(s.records.size(), 10u);
  EXPECT_EQ(s.bad_records, 0u);
  EXPECT_LT(s.trailing_bytes, kRecordSize);
  // Every frame overran, so every frame made a record: each record follows the previous one, after the
  // records the ring dropped in between (which the record itself counts).
  EXPECT_EQ(s.records[0].frame, s.records[0].dropped_before);
  for (size_t i = 1; i < s.records.size(); ++i)
    ASSERT_EQ(s.records[i].frame, s.records[i - 1].frame + 1 + s.records[i].dropped_before) << "record " << i;
  std::printf("[ figures  ] killed writer left %zu whole records and %llu trailing bytes\n", s.records.size(),
              static_cast<unsigned long long>(s.trailing_bytes));
}

struct FakeSummary final : fw::log::SummarySink {
  std::vector<Summary> got;
  std::vector<std::string> stages;
  bool send(const Summary& s) override {
    got.push_back(s);
    stages.emplace_back(s.worst_stage);
    return true;
  }
};

TEST(MissLogWriter, SummariesAreAggregatedAndRateLimited) {
  const std::string dir = tempDir();
  const std::string path = dir + "/summary.log";
  OneStage o;
  o.cost = 3 * kMs;
  FakeSummary fake;
  fw::log::WriterConfig wc;
  wc.path = path.c_str();
  wc.summary = &fake;
  wc.journal_interval_ns = 60'000 * kMs;
  fw::log::MissLogWriter w;
  ASSERT_EQ(w.open(wc, o.exec), fw::Status::Ok);
  o.exec.setSink(&w);
  o.exec.run(30);
  w.drain();
  w.maybeSummarise(10'000 * kMs);  // 10 s after start: too early
  EXPECT_TRUE(fake.got.empty());
  w.maybeSummarise(61'000 * kMs);
  ASSERT_EQ(fake.got.size(), 1u);
  EXPECT_EQ(fake.got[0].new_records, 30u);
  EXPECT_EQ(fake.got[0].new_misses, 0u);  // overruns only
  EXPECT_EQ(fake.stages[0], "work");
  w.maybeSummarise(200'000 * kMs);  // nothing new: no message
  EXPECT_EQ(fake.got.size(), 1u);
  o.exec.run(3);
  w.drain();
  w.maybeSummarise(210'000 * kMs);
  ASSERT_EQ(fake.got.size(), 2u);
  EXPECT_EQ(fake.got[1].new_records, 3u);
  EXPECT_EQ(fake.got[1].total_records, 33u);
  w.stop();
}

TEST(LogReview, BlamesPerStageAndCountsMissesPerHour) {
  std::vector<uint8_t> f = image(0);
  auto add = [&](MissRecord r) {
    uint8_t b[kRecordSize];
    fw::log::encodeRecord(r, b);
    f.insert(f.end(), b, b + kRecordSize);
  };
  const int64_t hour = 3'600'000'000'000;
  const int64_t base = 1'800'000'000'000'000'000 / hour * hour;
  for (int i = 0; i < 6; ++i) {
    MissRecord r = sample(static_cast<uint64_t>(i));
    r.t_wall_ns = base + (i < 4 ? 10 : hour + 10);
    r.blamed = i < 5 ? 2 : 4;
    if (i == 3) r.flags = MissRecord::kOverrun;  // over budget but in time
    r.t_end_ns = r.t_release_ns + (i == 1 ? 95 : 50) * kMs;
    add(r);
  }
  const auto rv = fw::log::review({fw::log::scanLog(f)}, 3);
  EXPECT_EQ(rv.records, 6u);
  EXPECT_EQ(rv.misses, 5u);
  EXPECT_EQ(rv.overruns_only, 1u);
  ASSERT_EQ(rv.misses_per_hour.size(), 2u);
  EXPECT_EQ(rv.misses_per_hour[0].first, base);
  EXPECT_EQ(rv.misses_per_hour[0].second, 3u);
  EXPECT_EQ(rv.misses_per_hour[1].second, 2u);
  ASSERT_EQ(rv.stages.size(), 5u);
  EXPECT_EQ(rv.stages[2].name, "knn");
  EXPECT_EQ(rv.stages[2].blamed, 5u);
  EXPECT_EQ(rv.stages[2].blamed_misses, 4u);
  EXPECT_EQ(rv.stages[4].blamed, 1u);
  EXPECT_EQ(rv.stages[2].max_us, 40'000u);
  ASSERT_EQ(rv.worst.size(), 3u);
  EXPECT_EQ(rv.worst[0].frame, 1u);
  EXPECT_EQ(rv.frame_max_us, 95'000u);
  EXPECT_EQ(rv.frame_hist[6], 5u);  // [45, 90) ms
  EXPECT_EQ(rv.frame_hist[7], 1u);  // [90, inf)
}

// The streaming scanner hands out the same records, events and damage whatever the chunking.
TEST(LogScanner, AnyChunkingGivesTheSameResult) {
  std::vector<uint8_t> f = image(40);
  fw::log::EventRecord e;
  e.kind = fw::log::EventRecord::kStart;
  std::snprintf(e.serial.data(), e.serial.size(), "KSN-7");
  uint8_t b[kRecordSize];
  fw::log::encodeEvent(e, b);
  f.insert(f.begin() + kHeaderSize, b, b + kRecordSize);                               // a start record first
  for (size_t i = 0; i < 300; ++i) f[kHeaderSize + 5 * kRecordSize + 17 + i] ^= 0x5a;  // corrupt ~3 records
  f.resize(f.size() - 70);                                                             // cut the last one
  const auto whole = fw::log::scanLog(f);
  ASSERT_EQ(whole.events.size(), 1u);
  EXPECT_STREQ(whole.events[0].serial.data(), "KSN-7");
  EXPECT_GT(whole.bad_records, 0u);
  EXPECT_EQ(whole.trailing_bytes, kRecordSize - 70);
  for (size_t chunk : {size_t{1}, size_t{7}, size_t{128}, size_t{129}, size_t{4096}}) {
    struct Count final : fw::log::LogVisitor {
      std::vector<uint64_t> frames;
      int events = 0;
      void onRecord(const MissRecord& r) override { frames.push_back(r.frame); }
      void onEvent(const fw::log::EventRecord&) override { ++events; }
    } c;
    fw::log::LogScanner sc(c);
    for (size_t off = 0; off < f.size(); off += chunk) sc.feed(f.data() + off, std::min(chunk, f.size() - off));
    sc.finish();
    ASSERT_EQ(c.frames.size(), whole.records.size()) << "chunk " << chunk;
    for (size_t i = 0; i < c.frames.size(); ++i) EXPECT_EQ(c.frames[i], whole.records[i].frame);
    EXPECT_EQ(c.events, 1);
    EXPECT_EQ(sc.badRecords(), whole.bad_records);
    EXPECT_EQ(sc.skippedBytes(), whole.skipped_bytes);
    EXPECT_EQ(sc.trailingBytes(), whole.trailing_bytes);
    EXPECT_EQ(sc.problems(), whole.problems);
  }
}

TEST(MissLog, EventRecordsRoundTripAndFailTheirChecks) {
  fw::log::EventRecord e;
  e.kind = fw::log::EventRecord::kKicksWithheld;
  e.flags = 1;
  e.count = 77;
  e.t_wall_ns = 1'800'000'000'000'000'123;
  e.t_mono_ns = 987654321;
  e.frames = 123456789012ull;
  e.misses = 4242;
  e.config_hash = 0x0123456789abcdefull;
  std::snprintf(e.firmware.data(), e.firmware.size(), "1.2.3-test");
  std::snprintf(e.serial.data(), e.serial.size(), "KIOSK-0042");
  uint8_t b[kRecordSize];
  fw::log::encodeEvent(e, b);
  fw::log::EventRecord d;
  ASSERT_TRUE(fw::log::decodeEvent(b, d));
  EXPECT_EQ(d.kind, e.kind);
  EXPECT_EQ(d.flags, e.flags);
  EXPECT_EQ(d.count, 77u);
  EXPECT_EQ(d.t_wall_ns, e.t_wall_ns);
  EXPECT_EQ(d.t_mono_ns, e.t_mono_ns);
  EXPECT_EQ(d.frames, e.frames);
  EXPECT_EQ(d.misses, e.misses);
  EXPECT_EQ(d.config_hash, e.config_hash);
  EXPECT_STREQ(d.firmware.data(), "1.2.3-test");
  EXPECT_STREQ(d.serial.data(), "KIOSK-0042");
  MissRecord r;
  EXPECT_FALSE(fw::log::decodeRecord(b, r));  // another magic
  b[60] ^= 1;
  EXPECT_FALSE(fw::log::decodeEvent(b, d));  // CRC
}

struct FakeHealth {
  fw::log::HealthSample s;
  static void sample(void* ctx, fw::log::HealthSample* out) { *out = static_cast<FakeHealth*>(ctx)->s; }
};

// Identity: a start record at open, the hourly record when the wall-clock hour changes, health events for
// the sampler's rises (kicks withheld at most once a second), a stop record at a clean stop.
TEST(MissLogWriter, IdentityAndHealthEventRecords) {
  const std::string dir = tempDir();
  const std::string path = dir + "/identity.log";
  OneStage o;
  o.cost = 3 * kMs;
  FakeHealth fh;
  fw::log::WriterConfig wc;
  wc.path = path.c_str();
  wc.thermal_path = "";
  wc.kiosk_serial = "KSN-0099";
  wc.firmware_version = "9.8.7";
  wc.config_hash = 0xfeedull;
  wc.after_watchdog_reset = true;
  wc.health = &FakeHealth::sample;
  wc.health_ctx = &fh;
  const int64_t hour = 3'600'000'000'000;
  {
    fw::log::MissLogWriter w;
    ASSERT_EQ(w.open(wc, o.exec), fw::Status::Ok);
    o.exec.setSink(&w);
    o.exec.run(3);
    w.drain();
    const int64_t now = (1'800'000'000'000'000'000 / hour + 1) * hour;  // another hour than the start's
    fh.s = {3, 0, 1, 0};
    w.maybeIdentity(now);  // camera lost, hourly identity
    fh.s = {4, 5, 1, 1};
    w.maybeIdentity(now + 1000);  // kicks withheld (5), camera back
    fh.s = {5, 9, 1, 1};
    w.maybeIdentity(now + 2000);           // 4 more kicks: within the second, held back
    w.maybeIdentity(now + 1'500'000'000);  // ... now written
    fh.s = {5, 11, 1, 1};
    w.maybeIdentity(now + 1'600'000'000);  // 2 more, held back ...
    w.stop();                              // ... and flushed at the stop
  }
  const auto s = fw::log::scanLog(readAll(path));
  ASSERT_TRUE(s.header_ok);
  EXPECT_EQ(s.header.version, fw::log::kLogVersion);
  EXPECT_EQ(s.records.size(), 3u);
  EXPECT_EQ(s.bad_records, 0u);
  std::vector<std::string> kinds;
  for (const auto& e : s.events) {
    kinds.emplace_back(fw::log::eventKindName(e.kind));
    EXPECT_STREQ(e.serial.data(), "KSN-0099");
    EXPECT_STREQ(e.firmware.data(), "9.8.7");
    EXPECT_EQ(e.config_hash, 0xfeedull);
  }
  const std::vector<std::string> want = {"start",
                                         "camera lost",
                                         "identity",
                                         "camera back",
                                         "watchdog kicks withheld",
                                         "watchdog kicks withheld",
                                         "watchdog kicks withheld",
                                         "identity",
                                         "stop"};
  EXPECT_EQ(kinds, want);
  ASSERT_EQ(s.events.size(), want.size());
  EXPECT_EQ(s.events[0].flags, fw::log::EventRecord::kAfterWatchdogReset);
  EXPECT_EQ(s.events[4].count, 5u);
  EXPECT_EQ(s.events[5].count, 4u);
  EXPECT_EQ(s.events[6].count, 2u);
  EXPECT_EQ(s.events.back().frames, 5u);  // the sampler's frame count
  EXPECT_EQ(s.events.back().misses, 0u);  // (overruns only)
}

// A log written by the firmware before the event records existed (version 1: header and miss records
// only, kept as tests/firmware/log/data/v1-deadline.log, written by backreach run of that firmware with
// --fault stall:knn:60@10x2/20) still reads.
TEST(MissLog, VersionOneLogStillReads) {
  const auto s = fw::log::scanLog(readAll(BACKREACH_V1_LOG));
  ASSERT_TRUE(s.header_ok);
  EXPECT_EQ(s.header.version, 1u);
  EXPECT_TRUE(s.events.empty());
  EXPECT_EQ(s.bad_records, 0u);
  ASSERT_EQ(s.records.size(), 6u);
  const uint64_t frames[] = {10, 11, 30, 31, 50, 51};
  for (size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(s.records[i].frame, frames[i]);
    EXPECT_STREQ(s.header.names[s.records[i].blamed].data(), "knn");
  }
}

}  // namespace

// ---- Impossible records (a CRC-valid record whose values cannot come from the executive) -------------------

namespace {

MissRecord plausibleRecord() {
  MissRecord r;
  r.frame = 7;
  r.t_release_ns = 1000 * kMs;
  r.t_end_ns = 1050 * kMs;
  r.flags = MissRecord::kMissed;
  r.stage_count = 3;
  r.blamed = 1;
  return r;
}

std::vector<uint8_t> encodeAll(const std::vector<MissRecord>& rs) {
  std::vector<uint8_t> out(rs.size() * kRecordSize);
  for (size_t i = 0; i < rs.size(); ++i) fw::log::encodeRecord(rs[i], out.data() + i * kRecordSize);
  return out;
}

}  // namespace

TEST(MissLogDamage, FrameTimeSaturatesInsteadOfOverflowing) {
  MissRecord r;
  r.t_release_ns = INT64_MIN + 5;
  r.t_end_ns = INT64_MAX - 5;
  EXPECT_EQ(r.frameTimeUs(), INT64_MAX / 1000);
  r.t_release_ns = INT64_MAX;
  r.t_end_ns = INT64_MIN;
  EXPECT_EQ(r.frameTimeUs(), INT64_MIN / 1000);
  EXPECT_EQ(plausibleRecord().frameTimeUs(), 50'000);
}

TEST(MissLogDamage, ImpossibleRecordsAreCountedAsDamagedNotData) {
  std::vector<MissRecord> rs(5, plausibleRecord());
  rs[1].t_end_ns = rs[1].t_release_ns - 1;                                  // ends before its release
  rs[2].t_release_ns = -5;                                                  // before the monotonic clock's start
  rs[3].t_end_ns = rs[3].t_release_ns + fw::log::kMaxPlausibleFrameNs + 1;  // a frame of more than a day
  rs[4].blamed = 3;                                                         // past its stage count
  for (size_t i = 0; i < rs.size(); ++i) rs[i].frame = i;
  const auto s = fw::log::scanLog(encodeAll(rs));
  ASSERT_EQ(s.records.size(), 1u);
  EXPECT_EQ(s.records[0].frame, 0u);
  EXPECT_EQ(s.impossible_records, 4u);
  EXPECT_EQ(s.bad_records, 0u);  // their CRCs hold: no resynchronisation
  const auto rv = fw::log::review({s}, 5);
  EXPECT_EQ(rv.impossible_records, 4u);
  EXPECT_EQ(rv.records, 1u);
  EXPECT_EQ(rv.frame_max_us, 50'000u);
  // The longest plausible frame is data, and its frame time saturates the review's 32-bit figures.
  MissRecord longest = plausibleRecord();
  longest.t_end_ns = longest.t_release_ns + fw::log::kMaxPlausibleFrameNs;
  const auto s2 = fw::log::scanLog(encodeAll({longest}));
  ASSERT_EQ(s2.records.size(), 1u);
  EXPECT_EQ(fw::log::review({s2}, 1).frame_max_us, UINT32_MAX);
}

// The checked-in reproducer (and the shared one where it is beside the checkout): one whole record whose
// end is far from its release, which `backreach log` used to print as a frame of thousands of years.
TEST(MissLogDamage, TheFuzzReproducerIsOneImpossibleRecord) {
  const std::string checked_in =
      std::string(BACKREACH_SOURCE_DIR) + "/tests/fuzz/corpus/misslog/signed-overflow-frameTimeUs.log";
  const std::string shared = std::string(BACKREACH_DATA_DIR) + "/../fuzz/misslog/signed-overflow-frameTimeUs.log";
  for (const std::string& path : {checked_in, shared}) {
    const std::vector<uint8_t> bytes = readAll(path);
    if (bytes.empty() && path == shared) {
      std::printf("skipped: %s is not beside the checkout\n", path.c_str());
      continue;
    }
    ASSERT_FALSE(bytes.empty()) << path;
    const auto s = fw::log::scanLog(bytes);
    EXPECT_EQ(s.records.size(), 0u) << path;
    EXPECT_EQ(s.impossible_records, 1u) << path;
  }
}
