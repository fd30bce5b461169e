// backreach log FILE...: the maintainers' review of deadline-miss logs. Text by default: totals, misses per
// hour, blame per stage, histograms of frame and stage times, the worst frames with every stage's time.
// --json: one JSON object; --csv: one row per record. Truncated or corrupt files are reported (stderr, and
// "problems" in JSON) and their bad records skipped; the exit status is 1 only when no file could be read.
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/io/io_error.hpp"
#include "firmware/log/log_review.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach log [options] FILE [FILE...]\n"
    "  Reviews deadline-miss logs (a log and its rotated siblings: give the oldest first, e.g.\n"
    "  backreach log deadline.log.2 deadline.log.1 deadline.log).\n"
    "  --worst N   frames listed with their stage timings (default 10)\n"
    "  --json      one JSON object on stdout\n"
    "  --csv       one CSV row per record on stdout\n";

std::string isoHour(int64_t wall_ns) {
  const time_t t = static_cast<time_t>(wall_ns / 1'000'000'000);
  tm g{};
  gmtime_r(&t, &g);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%MZ", &g);
  return b;
}
std::string isoTime(int64_t wall_ns) {
  const time_t t = static_cast<time_t>(wall_ns / 1'000'000'000);
  tm g{};
  gmtime_r(&t, &g);
  char b[48];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%S", &g);
  char out[64];
  std::snprintf(out, sizeof out, "%s.%03lldZ", b, static_cast<long long>((wall_ns / 1'000'000) % 1000));
  return out;
}

const char* histLabel(size_t b) {
  static const char* const k[] = {"<1 ms", "1-2 ms", "2-5 ms", "5-10 ms", "10-20 ms", "20-45 ms", "45-90 ms", ">=90 ms"};
  return b < sizeof k / sizeof k[0] ? k[b] : "?";
}

std::string stageName(const fw::log::Review& rv, uint8_t s) {
  return s < rv.stages.size() ? rv.stages[s].name : std::string("none");
}

void flags(const fw::log::MissRecord& r, char* b, size_t n) {
  std::snprintf(b, n, "%s%s%s", (r.flags & fw::log::MissRecord::kMissed) ? "miss" : "late-stage",
                (r.flags & fw::log::MissRecord::kNoFrame) ? "+noframe" : "", "");
}

void printText(const fw::log::Review& rv) {
  std::printf("deadline log: %llu file(s), %llu records: %llu deadline misses, %llu stage overruns in time\n",
              static_cast<unsigned long long>(rv.files), static_cast<unsigned long long>(rv.records),
              static_cast<unsigned long long>(rv.misses), static_cast<unsigned long long>(rv.overruns_only));
  if (rv.records) {
    std::printf("  from %s to %s; frame period %.1f ms\n", isoTime(rv.first_wall_ns).c_str(),
                isoTime(rv.last_wall_ns).c_str(), rv.period_ns / 1e6);
    std::printf("  periods skipped after misses %llu, records lost to a full ring %llu, frames without a sensor frame %llu\n",
                static_cast<unsigned long long>(rv.skipped_periods), static_cast<unsigned long long>(rv.dropped),
                static_cast<unsigned long long>(rv.no_frame));
  }
  if (rv.bad_records || rv.trailing_bytes || rv.impossible_records)
    std::printf("  damaged: %llu bad record(s) skipped (%llu bytes), %llu record(s) with impossible values skipped, "
                "%llu trailing bytes of an incomplete record\n",
                static_cast<unsigned long long>(rv.bad_records), static_cast<unsigned long long>(rv.skipped_bytes),
                static_cast<unsigned long long>(rv.impossible_records), static_cast<unsigned long long>(rv.trailing_bytes));
  std::printf("\nmisses per hour (UTC):\n");
  if (rv.misses_per_hour.empty()) std::printf("  none\n");
  for (const auto& [h, n] : rv.misses_per_hour) std::printf("  %s  %llu\n", isoHour(h).c_str(), static_cast<unsigned long long>(n));
  std::printf("\nblame per stage (the stage with the largest overrun of its budget):\n");
  std::printf("  %-12s %9s %8s %8s %8s %10s %10s\n", "stage", "budget_us", "blamed", "misses", "share", "median_us", "max_us");
  for (const auto& st : rv.stages) {
    const double share = rv.misses ? 100.0 * double(st.blamed_misses) / double(rv.misses) : 0.0;
    std::printf("  %-12s %9u %8llu %8llu %7.1f%% %10u %10u\n", st.name.c_str(), st.budget_us,
                static_cast<unsigned long long>(st.blamed), static_cast<unsigned long long>(st.blamed_misses), share,
                st.median_us, st.max_us);
  }
  if (rv.unblamed)
    std::printf("  %-12s %9s %8s %8llu   (no stage over budget: the slack went to wake-up or preemption)\n", "(none)",
                "", "", static_cast<unsigned long long>(rv.unblamed));
  std::printf("\nframe time of the recorded frames (release to end), median %u us, max %u us:\n", rv.frame_median_us,
              rv.frame_max_us);
  uint64_t peak = 1;
  for (uint64_t c : rv.frame_hist) peak = c > peak ? c : peak;
  for (size_t b = 0; b < rv.frame_hist.size(); ++b) {
    const int bar = static_cast<int>(40.0 * double(rv.frame_hist[b]) / double(peak) + 0.5);
    std::printf("  %-9s %7llu %.*s\n", histLabel(b), static_cast<unsigned long long>(rv.frame_hist[b]), bar,
                "########################################");
  }
  std::printf("\nstage time histograms of the recorded frames (counts per bucket: <1 1-2 2-5 5-10 10-20 20-45 45-90 >=90 ms):\n");
  for (const auto& st : rv.stages) {
    std::printf("  %-12s", st.name.c_str());
    for (uint64_t c : st.hist) std::printf(" %6llu", static_cast<unsigned long long>(c));
    std::printf("\n");
  }
  std::printf("\nworst %zu frames:\n  %-8s %-24s %-11s %9s %-10s", rv.worst.size(), "frame", "time (UTC)", "kind", "frame_us", "blamed");
  for (const auto& st : rv.stages) std::printf(" %10.10s", st.name.c_str());
  std::printf("\n");
  for (const auto& r : rv.worst) {
    char f[32];
    flags(r, f, sizeof f);
    std::printf("  %-8llu %-24s %-11s %9lld %-10s", static_cast<unsigned long long>(r.frame), isoTime(r.t_wall_ns).c_str(),
                f, static_cast<long long>(r.frameTimeUs()), stageName(rv, r.blamed).c_str());
    for (size_t i = 0; i < rv.stages.size(); ++i) std::printf(" %10u", i < r.stage_count ? r.stage_us[i] : 0u);
    std::printf("\n");
  }
}

void recordJson(Json& j, const fw::log::Review& rv, const fw::log::MissRecord& r) {
  j.beginObject();
  j.kv("frame", r.frame).kv("wall", isoTime(r.t_wall_ns).c_str());
  j.kv("missed", bool(r.flags & fw::log::MissRecord::kMissed)).kv("no_sensor_frame", bool(r.flags & fw::log::MissRecord::kNoFrame));
  j.kv("frame_us", r.frameTimeUs()).kv("blamed", stageName(rv, r.blamed).c_str());
  j.kv("wake_us", r.wake_us).kv("sensor_age_us", r.sensor_age_us).kv("latency_us", r.latency_us);
  j.kv("skipped_periods", uint32_t{r.skipped_periods});
  if (r.cpu_temp_dc != -32768) j.kv("cpu_temp_c", r.cpu_temp_dc / 10.0);
  if (r.load_x100 != 0xffff) j.kv("load", r.load_x100 / 100.0);
  j.beginObject("stage_us");
  for (size_t i = 0; i < rv.stages.size() && i < r.stage_count; ++i) j.kv(rv.stages[i].name.c_str(), r.stage_us[i]);
  j.endObject();
  j.endObject();
}

void printJson(const fw::log::Review& rv) {
  Json j(stdout);
  j.beginObject();
  j.kv("files", rv.files).kv("records", rv.records).kv("misses", rv.misses).kv("overruns_in_time", rv.overruns_only);
  j.kv("no_sensor_frame", rv.no_frame).kv("ring_drops", rv.dropped).kv("skipped_periods", rv.skipped_periods);
  j.kv("bad_records", rv.bad_records).kv("skipped_bytes", rv.skipped_bytes).kv("trailing_bytes", rv.trailing_bytes);
  j.kv("impossible_records", rv.impossible_records);
  j.beginArray("problems");
  for (const auto& p : rv.problems) j.kv(nullptr, p.c_str());
  j.endArray();
  if (rv.records) j.kv("first", isoTime(rv.first_wall_ns).c_str()).kv("last", isoTime(rv.last_wall_ns).c_str());
  j.kv("period_ms", rv.period_ns / 1e6);
  j.beginArray("misses_per_hour");
  for (const auto& [h, n] : rv.misses_per_hour) j.beginObject().kv("hour", isoHour(h).c_str()).kv("misses", n).endObject();
  j.endArray();
  j.beginArray("stages");
  for (const auto& st : rv.stages) {
    j.beginObject().kv("name", st.name.c_str()).kv("budget_us", st.budget_us).kv("blamed", st.blamed);
    j.kv("blamed_misses", st.blamed_misses).kv("over_budget", st.over_budget).kv("median_us", st.median_us).kv("max_us", st.max_us);
    j.beginArray("hist");
    for (uint64_t c : st.hist) j.value(double(c));
    j.endArray().endObject();
  }
  j.endArray();
  j.kv("unblamed_misses", rv.unblamed);
  j.beginObject("frame_time").kv("median_us", rv.frame_median_us).kv("max_us", rv.frame_max_us);
  j.beginArray("hist_edges_ms");
  for (size_t b = 0; b + 1 < fw::log::kHistEdgesMs.size(); ++b) j.value(fw::log::kHistEdgesMs[b]);
  j.endArray();
  j.beginArray("hist");
  for (uint64_t c : rv.frame_hist) j.value(double(c));
  j.endArray().endObject();
  j.beginArray("worst");
  for (const auto& r : rv.worst) recordJson(j, rv, r);
  j.endArray();
  j.endObject();
  j.line();
}

void printCsv(const fw::log::Review& rv) {
  std::printf("frame,wall,missed,no_sensor_frame,frame_us,blamed,wake_us,sensor_age_us,latency_us,skipped_periods,cpu_temp_c,load");
  for (const auto& st : rv.stages) std::printf(",%s_us", st.name.c_str());
  std::printf("\n");
  for (const auto& r : rv.all) {
    std::printf("%llu,%s,%d,%d,%lld,%s,%d,%d,%d,%u,", static_cast<unsigned long long>(r.frame), isoTime(r.t_wall_ns).c_str(),
                (r.flags & fw::log::MissRecord::kMissed) ? 1 : 0, (r.flags & fw::log::MissRecord::kNoFrame) ? 1 : 0,
                static_cast<long long>(r.frameTimeUs()), stageName(rv, r.blamed).c_str(), r.wake_us, r.sensor_age_us,
                r.latency_us, unsigned{r.skipped_periods});
    if (r.cpu_temp_dc != -32768) std::printf("%.1f", r.cpu_temp_dc / 10.0);
    std::printf(",");
    if (r.load_x100 != 0xffff) std::printf("%.2f", r.load_x100 / 100.0);
    for (size_t i = 0; i < rv.stages.size(); ++i) std::printf(",%u", i < r.stage_count ? r.stage_us[i] : 0u);
    std::printf("\n");
  }
}

}  // namespace

int cmdLog(int argc, char** argv) {
  Args a("log", argc, argv);
  uint32_t worst = 10;
  bool json = false, csv = false;
  std::vector<const char*> files;
  while (!a.done()) {
    const char* o = a.next();
    bool ok = true;
    if (!std::strcmp(o, "--help") || !std::strcmp(o, "-h")) {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (!std::strcmp(o, "--worst")) ok = a.u32(o, worst, 0, 100000);
    else if (!std::strcmp(o, "--json")) json = true;
    else if (!std::strcmp(o, "--csv")) csv = true;
    else if (o[0] == '-' && o[1]) ok = a.fail("unknown option '%s'", o);
    else files.push_back(o);
    if (!ok) return 2;
  }
  if (files.empty()) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  if (json && csv) {
    std::fputs("backreach log: --json and --csv are exclusive\n", stderr);
    return 2;
  }
  std::vector<fw::log::LogScan> scans;
  for (const char* f : files) {
    std::vector<uint8_t> bytes;
    fw::io::IoError err;
    if (fw::io::readFileBytes(f, &bytes, &err) != fw::Status::Ok) {
      std::fprintf(stderr, "backreach log: %s\n", err.text);
      continue;
    }
    fw::log::LogScan s = fw::log::scanLog(bytes);
    for (auto& p : s.problems) {
      p = std::string(f) + ": " + p;
      std::fprintf(stderr, "backreach log: warning: %s\n", p.c_str());
    }
    scans.push_back(std::move(s));
  }
  if (scans.empty()) return 1;
  const fw::log::Review rv = fw::log::review(scans, worst);
  if (json) printJson(rv);
  else if (csv) printCsv(rv);
  else printText(rv);
  return 0;
}

}  // namespace cli
