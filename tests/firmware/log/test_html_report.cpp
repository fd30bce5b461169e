// The HTML report of deadline-miss logs (firmware/log/html_report.hpp): its time bins and quantiles, what
// the builder counts (blame, hours on and off, frames run, identity), a damaged log stated plainly, the
// version 1 log, and a year of one kiosk's log (a million records) read and rendered in bounded memory,
// measured in bytes held (tests/alloc_counter), not in time.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "firmware/log/html_report.hpp"
#include "firmware/log/miss_log.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"

namespace {

using fw::log::EventRecord;
using fw::log::kHeaderSize;
using fw::log::kRecordSize;
using fw::log::MissRecord;
constexpr int64_t kMs = 1'000'000;
constexpr int64_t kHour = 3'600'000'000'000;
constexpr int64_t kBase = 1'800'000'000'000'000'000 / kHour * kHour;  // an hour boundary in 2027

fw::log::LogHeader header() {
  fw::log::LogHeader h;
  h.stage_count = 4;
  h.period_ns = 45 * kMs;
  const char* names[] = {"acquire", "knn", "cluster", "publish"};
  const uint32_t budgets[] = {500, 12000, 2000, 500};
  for (int i = 0; i < 4; ++i) {
    std::snprintf(h.names[size_t(i)].data(), fw::log::kStageNameBytes, "%s", names[i]);
    h.budget_us[size_t(i)] = budgets[i];
  }
  return h;
}

// A miss record of frame f at wall time t; `stalled`: cluster took 80 ms (and is blamed).
MissRecord rec(uint64_t f, int64_t t, bool stalled) {
  MissRecord r;
  r.frame = f;
  r.t_release_ns = int64_t(f) * 45 * kMs;
  r.stage_count = 4;
  r.stage_us = {100, stalled ? 9000u : 30000u, stalled ? 80000u : 1500u, 50};
  r.blamed = stalled ? 2 : 1;
  r.t_end_ns = r.t_release_ns + int64_t(r.stage_us[0] + r.stage_us[1] + r.stage_us[2] + r.stage_us[3]) * 1000;
  r.t_wall_ns = t;
  r.flags = MissRecord::kMissed | MissRecord::kOverrun;
  return r;
}

EventRecord ev(uint8_t kind, int64_t t, uint64_t frames) {
  EventRecord e;
  e.kind = kind;
  e.t_wall_ns = t;
  e.frames = frames;
  e.config_hash = 0xabcdef;
  std::snprintf(e.firmware.data(), e.firmware.size(), "2.0.0");
  std::snprintf(e.serial.data(), e.serial.size(), "KSN-0001");
  return e;
}

struct Image {
  std::vector<uint8_t> b;
  Image() {
    b.resize(kHeaderSize);
    fw::log::encodeHeader(header(), b.data());
  }
  void add(const MissRecord& r) {
    uint8_t x[kRecordSize];
    fw::log::encodeRecord(r, x);
    b.insert(b.end(), x, x + kRecordSize);
  }
  void add(const EventRecord& e) {
    uint8_t x[kRecordSize];
    fw::log::encodeEvent(e, x);
    b.insert(b.end(), x, x + kRecordSize);
  }
};

void build(fw::log::ReportBuilder& b, const std::vector<uint8_t>& bytes, const char* name = "test.log") {
  b.beginFile(name);
  fw::log::LogScanner sc(b);
  sc.feed(bytes.data(), bytes.size());
  sc.finish();
  b.endFile(sc);
}

size_t count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
  return n;
}

std::string firstBlameBar(const std::string& html) {
  const std::string key = "class=\"blame-bar\" data-stage=\"";
  const size_t at = html.find(key);
  if (at == std::string::npos) return "";
  return html.substr(at + key.size(), html.find('"', at + key.size()) - at - key.size());
}

TEST(TimeHist, BinsCoverEveryValueAndQuantilesStayWithinABin) {
  for (uint64_t us = 0; us < (1ull << 32); us = us < 100 ? us + 1 : us + us / 7 + 1) {
    const uint32_t v = static_cast<uint32_t>(us);
    const uint32_t b = fw::log::TimeHist::binOf(v);
    ASSERT_LT(b, fw::log::TimeHist::kBins) << v;
    ASSERT_LE(fw::log::TimeHist::lowerUs(b), v) << v;
    ASSERT_GT(fw::log::TimeHist::upperUs(b), v) << v;
    ASSERT_LE(double(fw::log::TimeHist::upperUs(b) - fw::log::TimeHist::lowerUs(b)), std::max(1.0, v / 15.0)) << v;
  }
  fw::log::TimeHist h;
  std::vector<uint32_t> v;
  uint64_t x = 12345;
  for (int i = 0; i < 10000; ++i) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    v.push_back(static_cast<uint32_t>(100 + (x >> 33) % 60000));
    h.add(v.back());
  }
  std::sort(v.begin(), v.end());
  for (double q : {0.5, 0.9, 0.99}) {
    const double exact = v[size_t(q * double(v.size())) - 1];
    EXPECT_NEAR(h.quantileUs(q), exact, exact * 0.07) << q;
  }
  EXPECT_EQ(h.quantileUs(1.0), v.back());
  EXPECT_EQ(h.max_us, v.back());
}

// Two days with a night off, a restart, a camera reconnect and a periodic stall in one stage.
TEST(HtmlReport, CountsBlameHoursFramesAndIdentity) {
  Image im;
  im.add(ev(EventRecord::kStart, kBase, 0));
  uint64_t f = 0;
  for (int h = 0; h < 10; ++h) {  // on for 10 hours: 6 misses an hour, every third one a stall
    if (h) im.add(ev(EventRecord::kHourly, kBase + h * kHour, f));
    for (int k = 0; k < 6; ++k) im.add(rec(f += 500, kBase + h * kHour + (k + 1) * 60'000 * kMs, k % 3 == 0));
  }
  im.add(ev(EventRecord::kStop, kBase + 10 * kHour, f + 100));
  // Off for 14 hours, then a restart after a watchdog reset, a camera lost and back.
  EventRecord st = ev(EventRecord::kStart, kBase + 24 * kHour, 0);
  st.flags = EventRecord::kAfterWatchdogReset;
  im.add(st);
  im.add(rec(3, kBase + 24 * kHour + kMs, false));
  im.add(ev(EventRecord::kCameraLost, kBase + 24 * kHour + 2 * kMs, 10));
  im.add(ev(EventRecord::kCameraBack, kBase + 24 * kHour + 3 * kMs, 20));
  im.add(ev(EventRecord::kHourly, kBase + 25 * kHour, 80'000));
  fw::log::ReportBuilder b(5);
  build(b, im.b);
  EXPECT_EQ(b.records, 61u);
  EXPECT_EQ(b.misses, 61u);
  EXPECT_EQ(b.blamed_misses[2], 20u);
  EXPECT_EQ(b.blamed_misses[1], 41u);
  EXPECT_EQ(b.stage_hist[2].max_us, 80000u);
  EXPECT_EQ(b.starts, 2u);
  EXPECT_EQ(b.after_watchdog_reset, 1u);
  EXPECT_EQ(b.boots(), 2u);
  EXPECT_EQ(b.framesRun(), f + 100 + 80'000);  // the stop record's count, then the last identity record's
  EXPECT_EQ(b.hours.size(), 13u);              // 10 on, the stop's, the restart's and the next: the night is a gap
  ASSERT_EQ(b.worst.size(), 5u);
  for (const auto& w : b.worst) EXPECT_EQ(w.r.blamed, 2);
  EXPECT_EQ(b.serial(), "KSN-0001");
  ASSERT_EQ(b.versions.size(), 1u);
  EXPECT_EQ(b.versions[0].name, "2.0.0");
  fw::log::KioskPage page;
  page.title = "KSN-0001";
  page.dumps.push_back(
      {"bb/blackbox-000.brec", b.worst[0].r.frame - 50, b.worst[0].r.frame + 22, b.worst[0].r.frame, "deadline miss"});
  const std::string html = fw::log::renderKioskHtml(b, page);
  // Blame: the stage blamed for most misses is the first bar; here that is knn (41) before cluster (20).
  EXPECT_EQ(firstBlameBar(html), "knn");
  EXPECT_NE(html.find("No damage"), std::string::npos);
  EXPECT_NE(html.find("after a watchdog reset"), std::string::npos);
  EXPECT_NE(html.find("camera lost"), std::string::npos);
  EXPECT_EQ(count(html, "class=\"dump\""), 1u);  // only the frame the dump holds links to it
  EXPECT_EQ(count(html, "class=\"off\""), 13u);  // the hours without records (11..23) are drawn as gaps
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(html.find("http"), std::string::npos);  // nothing fetched
}

TEST(HtmlReport, DamagedLogIsStatedPlainlyAndTheRestDrawn) {
  Image im;
  im.add(ev(EventRecord::kStart, kBase, 0));
  for (uint64_t f = 0; f < 50; ++f) im.add(rec(f * 3, kBase + int64_t(f) * kMs * 1000, f % 2 == 0));
  std::vector<uint8_t> d = im.b;
  for (size_t i = 0; i < 200; ++i) d[kHeaderSize + 10 * kRecordSize + i] ^= 0xff;  // two records destroyed
  d.resize(d.size() - 40);                                                         // the last one cut
  fw::log::ReportBuilder b;
  build(b, d, "cut.log");
  EXPECT_EQ(b.records, 47u);  // 50 - 2 destroyed (200 bytes into two records) - 1 cut
  const std::string html = fw::log::renderKioskHtml(b, {});
  EXPECT_NE(html.find("This log is damaged"), std::string::npos);
  EXPECT_NE(html.find("bad record(s) skipped"), std::string::npos);
  EXPECT_NE(html.find("88 trailing byte(s) of an incomplete record"), std::string::npos);
  EXPECT_EQ(firstBlameBar(html), "cluster");  // the rest is still drawn
  EXPECT_NE(html.find("id=\"timeline-svg\""), std::string::npos);
  EXPECT_NE(html.find("class=\"frame-hist\""), std::string::npos);
}

TEST(HtmlReport, VersionOneLogSaysWhatItLacks) {
  fw::log::ReportBuilder b;
  b.beginFile(BACKREACH_V1_LOG);
  fw::log::LogScanner sc(b);
  std::string why;
  ASSERT_EQ(fw::log::streamLogFile(BACKREACH_V1_LOG, sc, nullptr, nullptr, &why), fw::Status::Ok) << why;
  b.endFile(sc);
  EXPECT_EQ(b.records, 6u);
  EXPECT_EQ(b.identity_records, 0u);
  EXPECT_EQ(b.framesRun(), 52u);  // at least: the last miss was frame 51
  const std::string html = fw::log::renderKioskHtml(b, {});
  EXPECT_NE(html.find("holds no event records"), std::string::npos);
  EXPECT_NE(html.find("not in the records"), std::string::npos);
  EXPECT_EQ(firstBlameBar(html), "knn");
}

// A year of one kiosk: a million miss records and an identity record each hour it was on (with a month
// off), streamed from a 128 MB file. The memory the read and the render hold is bounded by the bins, not
// by the records: the same year with a tenth of the records holds about as much.
struct YearLog {
  std::string path;
  uint64_t misses = 0, stalls = 0, on_hours = 0;
  YearLog(const char* name, uint64_t n) {
    const char* td = std::getenv("TMPDIR");
    path = std::string(td && *td ? td : "/tmp") + "/" + name + "-" + std::to_string(getpid()) + ".log";
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return;
    uint8_t h[kHeaderSize];
    fw::log::encodeHeader(header(), h);
    std::fwrite(h, 1, kHeaderSize, f);
    std::vector<uint8_t> buf;
    buf.reserve(4096 * kRecordSize);
    auto put = [&](const uint8_t* x) {
      buf.insert(buf.end(), x, x + kRecordSize);
      if (buf.size() >= 4096 * kRecordSize) {
        std::fwrite(buf.data(), 1, buf.size(), f);
        buf.clear();
      }
    };
    const int64_t hours = 365 * 24;
    const uint64_t per_hour = (n + uint64_t(hours) - 30 * 24 - 1) / uint64_t(hours - 30 * 24);
    uint64_t written = 0, frame = 0;
    uint8_t x[kRecordSize];
    for (int64_t hr = 0; hr < hours && written < n; ++hr) {
      if (hr >= 100 * 24 && hr < 130 * 24) continue;  // a month off
      ++on_hours;
      fw::log::encodeEvent(ev(hr == 0 ? EventRecord::kStart : EventRecord::kHourly, kBase + hr * kHour, frame), x);
      put(x);
      for (uint64_t k = 0; k < per_hour && written < n; ++k, ++written) {
        frame += 7;
        const bool stalled = written % 10 == 0;
        stalls += stalled;
        ++misses;
        fw::log::encodeRecord(rec(frame, kBase + hr * kHour + int64_t(k) * 40 * kMs, stalled), x);
        put(x);
      }
    }
    std::fwrite(buf.data(), 1, buf.size(), f);
    std::fclose(f);
  }
  ~YearLog() { std::remove(path.c_str()); }
};

struct Measured {
  int64_t peak_bytes = 0;
  size_t html_bytes = 0;
  uint64_t records = 0, misses = 0, hours = 0, blamed_cluster = 0;
  std::string first_bar;
};

Measured readAndRender(const std::string& path) {
  Measured m;
  alloc_counter::arm();
  {
    fw::log::ReportBuilder b(20);
    b.beginFile(path.c_str());
    fw::log::LogScanner sc(b);
    std::string why;
    if (fw::log::streamLogFile(path.c_str(), sc, nullptr, nullptr, &why) == fw::Status::Ok) {
      b.endFile(sc);
      const std::string html = fw::log::renderKioskHtml(b, {});
      m.html_bytes = html.size();
      m.first_bar = firstBlameBar(html);
    }
    m.records = b.records;
    m.misses = b.misses;
    m.hours = b.hours.size();
    m.blamed_cluster = b.blamed_misses[2];
  }
  m.peak_bytes = alloc_counter::peakBytesHeld();
  alloc_counter::disarm();
  return m;
}

TEST(HtmlReport, AMillionRecordsInBoundedMemory) {
  const YearLog small("backreach-year-100k", 100'000);
  const YearLog big("backreach-year-1m", 1'000'000);
  const Measured s = readAndRender(small.path);
  const Measured m = readAndRender(big.path);
  ASSERT_EQ(m.records, 1'000'000u);
  EXPECT_EQ(m.misses, big.misses);
  EXPECT_EQ(m.blamed_cluster, big.stalls);
  EXPECT_EQ(m.hours, big.on_hours);
  EXPECT_EQ(m.first_bar, "knn");  // 90% of the misses
  // The file is 128 MB; a vector of the records alone would hold 150 MB.
  EXPECT_LT(m.peak_bytes, 4 << 20) << "bytes held at the peak";
  EXPECT_LT(m.peak_bytes, s.peak_bytes + (256 << 10)) << "ten times the records should not need more memory";
  EXPECT_LT(m.html_bytes, 400'000u);
  std::printf(
      "[ figures  ] 1,000,000 records: peak %lld bytes held, page %zu bytes; 100,000 records: peak %lld bytes\n",
      static_cast<long long>(m.peak_bytes), m.html_bytes, static_cast<long long>(s.peak_bytes));
}

}  // namespace
