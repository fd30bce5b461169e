// backreach log FILE...: the maintainers' review of deadline-miss logs. Text by default: totals, misses per
// hour, blame per stage, histograms of frame and stage times, the worst frames with every stage's time.
// --json: one JSON object; --csv: one row per record. Truncated or corrupt files are reported (stderr, and
// "problems" in JSON) and their bad records skipped; the exit status is 1 only when no file could be read.
// --html OUT: a self-contained page with pictures (firmware/log/html_report.hpp), streamed in bounded
// memory; with folders instead of files, a fleet page (one row per folder: one kiosk's logs) and a page per
// kiosk beside it.
#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/log/html_report.hpp"
#include "firmware/log/log_review.hpp"
#include "firmware/record/reader.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach log [options] FILE [FILE...]\n"
    "  Reviews deadline-miss logs (a log and its rotated siblings: give the oldest first, e.g.\n"
    "  backreach log deadline.log.2 deadline.log.1 deadline.log).\n"
    "  --worst N   frames listed with their stage timings (default 10)\n"
    "  --json      one JSON object on stdout\n"
    "  --csv       one CSV row per record on stdout\n"
    "  --html OUT  a self-contained HTML report (SVG pictures, no script): misses per hour, health events,\n"
    "              blame, histograms against the budgets, p50/p99/max, the worst frames linked to the\n"
    "              black-box dumps beside the log. Streams: any size of log in bounded memory.\n"
    "usage: backreach log --html OUT.html DIR [DIR...]\n"
    "  The fleet view: each DIR holds one kiosk's logs (*.log, *.log.N); one row per kiosk, worst first,\n"
    "  each linking to its own page (OUT-DIRNAME.html beside OUT).\n";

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
  static const char* const k[] = {"<1 ms",    "1-2 ms",   "2-5 ms",   "5-10 ms",
                                  "10-20 ms", "20-45 ms", "45-90 ms", ">=90 ms"};
  return b < sizeof k / sizeof k[0] ? k[b] : "?";
}

std::string stageName(const fw::log::Review& rv, uint8_t s) {
  return s < rv.stages.size() ? rv.stages[s].name : std::string("none");
}

void flags(const fw::log::MissRecord& r, char* b, size_t n) {
  std::snprintf(b, n, "%s%s%s", (r.flags & fw::log::MissRecord::kMissed) ? "miss" : "late-stage",
                (r.flags & fw::log::MissRecord::kNoFrame) ? "+noframe" : "", "");
}

// The kiosk's identity from the newest event record (version 2 logs); null when the log has none.
const fw::log::EventRecord* identity(const std::vector<fw::log::LogScan>& scans) {
  for (auto s = scans.rbegin(); s != scans.rend(); ++s)
    if (!s->events.empty()) return &s->events.back();
  return nullptr;
}

void printText(const fw::log::Review& rv, const fw::log::EventRecord* id) {
  std::printf("deadline log: %llu file(s), %llu records: %llu deadline misses, %llu stage overruns in time\n",
              static_cast<unsigned long long>(rv.files), static_cast<unsigned long long>(rv.records),
              static_cast<unsigned long long>(rv.misses), static_cast<unsigned long long>(rv.overruns_only));
  if (id)
    std::printf("  kiosk %s, firmware %s, configuration %016llx\n", id->serial.data(), id->firmware.data(),
                static_cast<unsigned long long>(id->config_hash));
  if (rv.records) {
    std::printf("  from %s to %s; frame period %.1f ms\n", isoTime(rv.first_wall_ns).c_str(),
                isoTime(rv.last_wall_ns).c_str(), rv.period_ns / 1e6);
    std::printf(
        "  periods skipped after misses %llu, records lost to a full ring %llu, frames without a sensor frame %llu\n",
        static_cast<unsigned long long>(rv.skipped_periods), static_cast<unsigned long long>(rv.dropped),
        static_cast<unsigned long long>(rv.no_frame));
    if (rv.fault_records) {
      std::printf("  frames recorded with a stage fault %llu:", static_cast<unsigned long long>(rv.fault_records));
      for (const fw::log::StageReview& st : rv.stages)
        if (st.faulted) std::printf(" %s %llu", st.name.c_str(), static_cast<unsigned long long>(st.faulted));
      std::printf("\n");
    }
  }
  if (rv.bad_records || rv.trailing_bytes || rv.impossible_records)
    std::printf(
        "  damaged: %llu bad record(s) skipped (%llu bytes), %llu record(s) with impossible values skipped, "
        "%llu trailing bytes of an incomplete record\n",
        static_cast<unsigned long long>(rv.bad_records), static_cast<unsigned long long>(rv.skipped_bytes),
        static_cast<unsigned long long>(rv.impossible_records), static_cast<unsigned long long>(rv.trailing_bytes));
  std::printf("\nmisses per hour (UTC):\n");
  if (rv.misses_per_hour.empty()) std::printf("  none\n");
  for (const auto& [h, n] : rv.misses_per_hour)
    std::printf("  %s  %llu\n", isoHour(h).c_str(), static_cast<unsigned long long>(n));
  std::printf("\nblame per stage (the stage with the largest overrun of its budget):\n");
  std::printf("  %-12s %9s %8s %8s %8s %10s %10s\n", "stage", "budget_us", "blamed", "misses", "share", "median_us",
              "max_us");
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
  std::printf(
      "\nstage time histograms of the recorded frames (counts per bucket: <1 1-2 2-5 5-10 10-20 20-45 45-90 >=90 ms):\n");
  for (const auto& st : rv.stages) {
    std::printf("  %-12s", st.name.c_str());
    for (uint64_t c : st.hist) std::printf(" %6llu", static_cast<unsigned long long>(c));
    std::printf("\n");
  }
  std::printf("\nworst %zu frames:\n  %-8s %-24s %-11s %9s %-10s", rv.worst.size(), "frame", "time (UTC)", "kind",
              "frame_us", "blamed");
  for (const auto& st : rv.stages) std::printf(" %10.10s", st.name.c_str());
  std::printf(" %7s\n", "points");
  for (const auto& r : rv.worst) {
    char f[32];
    flags(r, f, sizeof f);
    std::printf("  %-8llu %-24s %-11s %9lld %-10s", static_cast<unsigned long long>(r.frame),
                isoTime(r.t_wall_ns).c_str(), f, static_cast<long long>(r.frameTimeUs()),
                stageName(rv, r.blamed).c_str());
    for (size_t i = 0; i < rv.stages.size(); ++i) std::printf(" %10u", i < r.stage_count ? r.stage_us[i] : 0u);
    if (r.point_budget) std::printf(" %7u\n", r.point_budget);
    else std::printf(" %7s\n", "-");
  }
}

void recordJson(Json& j, const fw::log::Review& rv, const fw::log::MissRecord& r) {
  j.beginObject();
  j.kv("frame", r.frame).kv("wall", isoTime(r.t_wall_ns).c_str());
  j.kv("missed", bool(r.flags & fw::log::MissRecord::kMissed))
      .kv("no_sensor_frame", bool(r.flags & fw::log::MissRecord::kNoFrame));
  j.kv("frame_us", r.frameTimeUs()).kv("blamed", stageName(rv, r.blamed).c_str());
  j.kv("wake_us", r.wake_us).kv("sensor_age_us", r.sensor_age_us).kv("latency_us", r.latency_us);
  j.kv("skipped_periods", uint32_t{r.skipped_periods});
  if (r.cpu_temp_dc != -32768) j.kv("cpu_temp_c", r.cpu_temp_dc / 10.0);
  if (r.load_x100 != 0xffff) j.kv("load", r.load_x100 / 100.0);
  if (r.point_budget) j.kv("point_budget", r.point_budget);  // the adaptive down-sampling's limit
  j.beginObject("stage_us");
  for (size_t i = 0; i < rv.stages.size() && i < r.stage_count; ++i) j.kv(rv.stages[i].name.c_str(), r.stage_us[i]);
  j.endObject();
  j.endObject();
}

void printJson(const fw::log::Review& rv, const fw::log::EventRecord* id) {
  Json j(stdout);
  j.beginObject();
  if (id) {
    char hash[24];
    std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(id->config_hash));
    j.kv("kiosk_serial", id->serial.data()).kv("firmware", id->firmware.data()).kv("config_hash", hash);
  }
  j.kv("files", rv.files).kv("records", rv.records).kv("misses", rv.misses).kv("overruns_in_time", rv.overruns_only);
  j.kv("stage_fault_records", rv.fault_records);
  j.kv("no_sensor_frame", rv.no_frame).kv("ring_drops", rv.dropped).kv("skipped_periods", rv.skipped_periods);
  j.kv("bad_records", rv.bad_records).kv("skipped_bytes", rv.skipped_bytes).kv("trailing_bytes", rv.trailing_bytes);
  j.kv("impossible_records", rv.impossible_records);
  j.beginArray("problems");
  for (const auto& p : rv.problems) j.kv(nullptr, p.c_str());
  j.endArray();
  if (rv.records) j.kv("first", isoTime(rv.first_wall_ns).c_str()).kv("last", isoTime(rv.last_wall_ns).c_str());
  j.kv("period_ms", rv.period_ns / 1e6);
  j.beginArray("misses_per_hour");
  for (const auto& [h, n] : rv.misses_per_hour)
    j.beginObject().kv("hour", isoHour(h).c_str()).kv("misses", n).endObject();
  j.endArray();
  j.beginArray("stages");
  for (const auto& st : rv.stages) {
    j.beginObject().kv("name", st.name.c_str()).kv("budget_us", st.budget_us).kv("blamed", st.blamed);
    j.kv("blamed_misses", st.blamed_misses)
        .kv("over_budget", st.over_budget)
        .kv("faulted", st.faulted)
        .kv("median_us", st.median_us)
        .kv("max_us", st.max_us);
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
  std::printf(
      "frame,wall,missed,no_sensor_frame,frame_us,blamed,wake_us,sensor_age_us,latency_us,skipped_periods,cpu_temp_c,load");
  for (const auto& st : rv.stages) std::printf(",%s_us", st.name.c_str());
  std::printf(",point_budget\n");
  for (const auto& r : rv.all) {
    std::printf("%llu,%s,%d,%d,%lld,%s,%d,%d,%d,%u,", static_cast<unsigned long long>(r.frame),
                isoTime(r.t_wall_ns).c_str(), (r.flags & fw::log::MissRecord::kMissed) ? 1 : 0,
                (r.flags & fw::log::MissRecord::kNoFrame) ? 1 : 0, static_cast<long long>(r.frameTimeUs()),
                stageName(rv, r.blamed).c_str(), r.wake_us, r.sensor_age_us, r.latency_us, unsigned{r.skipped_periods});
    if (r.cpu_temp_dc != -32768) std::printf("%.1f", r.cpu_temp_dc / 10.0);
    std::printf(",");
    if (r.load_x100 != 0xffff) std::printf("%.2f", r.load_x100 / 100.0);
    for (size_t i = 0; i < rv.stages.size(); ++i) std::printf(",%u", i < r.stage_count ? r.stage_us[i] : 0u);
    std::printf(",");
    if (r.point_budget) std::printf("%u", r.point_budget);  // empty: unknown (records before version 3)
    std::printf("\n");
  }
}

// ---- --html --------------------------------------------------------------------------------------------

namespace fs = std::filesystem;

double monoS() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return double(t.tv_sec) + double(t.tv_nsec) / 1e9;
}

struct Progress {
  const char* path = "";
  double last = 0;
  bool shown = false;
};
void showProgress(void* ctx, uint64_t done, uint64_t total) {
  auto* p = static_cast<Progress*>(ctx);
  if (total < (16u << 20) || done >= total) return;
  const double now = monoS();
  if (!p->shown) {
    std::fprintf(stderr, "backreach log: reading %s (%.0f MB)\n", p->path, total / 1e6);
    p->shown = true;
  }
  if (now - p->last < 1.0) return;
  p->last = now;
  std::fprintf(stderr, "backreach log: %s: %llu%% (%.0f of %.0f MB)\n", p->path,
               static_cast<unsigned long long>(100 * done / total), done / 1e6, total / 1e6);
}

// Black-box dumps (DIR/blackbox-NNN.brec, firmware/record/FORMAT.md) in `dir` and its sub-folders one level
// down: the frames each holds, from its MARK chunk.
void findDumps(const fs::path& dir, const fs::path& page_dir, std::vector<fw::log::DumpRef>& out) {
  std::vector<fs::path> cands;
  std::error_code ec;
  auto scan = [&](const fs::path& d) {
    std::error_code e2;
    for (fs::directory_iterator it(d, e2), end; !e2 && it != end; it.increment(e2)) {
      const std::string n = it->path().filename().string();
      if (n.rfind("blackbox-", 0) == 0 && n.size() > 14 && n.compare(n.size() - 5, 5, ".brec") == 0)
        cands.push_back(it->path());
    }
  };
  scan(dir);
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code e3;
    if (it->is_directory(e3)) scan(it->path());
  }
  std::sort(cands.begin(), cands.end());
  auto reader = std::make_unique<fw::rec::RecordingReader>();
  for (const fs::path& p : cands) {
    fw::ErrorText err;
    if (reader->open(p.c_str(), &err) != fw::Status::Ok) continue;
    fw::rec::ReadItem item;
    while (reader->next(item, &err) == fw::Status::Ok) {
      if (item.type != fw::rec::kChunkMark) continue;
      fw::log::DumpRef d;
      const uint64_t pre = item.mark.pre_frames ? item.mark.pre_frames - 1 : 0;
      d.trigger = item.mark.seq;
      d.first = d.trigger > pre ? d.trigger - pre : 0;
      d.last = d.trigger + item.mark.post_frames;
      d.reason = fw::rec::markReasonName(item.mark.reason);
      std::error_code e4;
      fs::path rel = fs::relative(p, page_dir, e4);
      d.href = e4 || rel.empty() ? p.string() : rel.string();
      out.push_back(d);
      break;
    }
    reader = std::make_unique<fw::rec::RecordingReader>();  // a fresh reader per file
  }
}

// Reads `files` (oldest first) into `b`; false when none could be read. `unread` counts those that could not.
bool readInto(fw::log::ReportBuilder& b, const std::vector<std::string>& files, size_t& unread) {
  bool any = false;
  for (const std::string& f : files) {
    Progress pr;
    pr.path = f.c_str();
    pr.last = monoS();
    b.beginFile(f.c_str());
    fw::log::LogScanner sc(b);
    std::string why;
    if (fw::log::streamLogFile(f.c_str(), sc, showProgress, &pr, &why) != fw::Status::Ok) {
      std::fprintf(stderr, "backreach log: %s\n", why.c_str());
      b.files.pop_back();
      b.fileError(f.c_str(), why.c_str());
      ++unread;
      continue;
    }
    b.endFile(sc);
    any = true;
    for (const std::string& p : sc.problems())
      std::fprintf(stderr, "backreach log: warning: %s: %s\n", f.c_str(), p.c_str());
    if (sc.problemsLeftOut())
      std::fprintf(stderr, "backreach log: warning: %s: ... and %llu more problems\n", f.c_str(),
                   (unsigned long long)sc.problemsLeftOut());
  }
  return any;
}

bool writeText(const std::string& path, const std::string& text) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) {
    std::fprintf(stderr, "backreach log: cannot write %s: %s\n", path.c_str(), std::strerror(errno));
    return false;
  }
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  if (std::fclose(f) != 0 || !ok) {
    std::fprintf(stderr, "backreach log: cannot write %s\n", path.c_str());
    return false;
  }
  return true;
}

fs::path dirOf(const std::string& p) {
  fs::path d = fs::path(p).parent_path();
  return d.empty() ? fs::path(".") : d;
}

// The logs in one kiosk's folder: *.log and *.log.N, a series oldest first (FILE.3, FILE.2, FILE.1, FILE).
std::vector<std::string> logsIn(const fs::path& dir) {
  struct F {
    std::string base;
    long n;
    std::string path;
  };
  std::vector<F> v;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code e2;
    if (!it->is_regular_file(e2)) continue;
    const std::string name = it->path().filename().string();
    const size_t at = name.find(".log");
    if (at == std::string::npos) continue;
    const std::string rest = name.substr(at + 4);
    long n = 0;
    if (!rest.empty()) {
      if (rest[0] != '.' || rest.size() < 2 || rest.find_first_not_of("0123456789", 1) != std::string::npos) continue;
      n = std::strtol(rest.c_str() + 1, nullptr, 10);
    }
    v.push_back({name.substr(0, at + 4), n, it->path().string()});
  }
  std::sort(v.begin(), v.end(), [](const F& a, const F& b) { return a.base != b.base ? a.base < b.base : a.n > b.n; });
  std::vector<std::string> out;
  for (const F& f : v) out.push_back(f.path);
  return out;
}

// The exit status once the report is out: 1 (with the count on stderr) when some inputs were left out of it.
int reportUnread(size_t unread, size_t total, const char* what) {
  if (!unread) return 0;
  std::fprintf(stderr, "backreach log: %zu of %zu %s could not be read (in full); the report leaves out what was not\n",
               unread, total, what);
  return 1;
}

int htmlReport(const char* out, const std::vector<const char*>& args, uint32_t worst) {
  const double t0 = monoS();
  size_t dirs = 0;
  for (const char* a : args) {
    struct stat st {};
    if (::stat(a, &st) == 0 && S_ISDIR(st.st_mode)) ++dirs;
  }
  if (dirs && dirs != args.size()) {
    std::fputs("backreach log: --html takes log files (one kiosk) or folders (a fleet), not both\n", stderr);
    return 2;
  }
  const fs::path page_dir = dirOf(out);
  size_t unread = 0;  // log files (or kiosk folders) left out of the report: the command then exits 1
  if (!dirs) {
    auto b = std::make_unique<fw::log::ReportBuilder>(worst);
    std::vector<std::string> files(args.begin(), args.end());
    if (!readInto(*b, files, unread)) return 1;
    fw::log::KioskPage page;
    page.title = b->serial().empty() ? fs::path(files.back()).filename().string() : b->serial();
    std::vector<fs::path> seen;
    for (const std::string& f : files) {
      const fs::path d = fs::weakly_canonical(dirOf(f));
      if (std::find(seen.begin(), seen.end(), d) != seen.end()) continue;
      seen.push_back(d);
      findDumps(d, fs::weakly_canonical(page_dir), page.dumps);
    }
    page.read_seconds = monoS() - t0;
    const std::string html = fw::log::renderKioskHtml(*b, page);
    if (!writeText(out, html)) return 1;
    std::fprintf(stderr, "backreach log: wrote %s (%.0f kB) from %llu records in %.2f s\n", out, html.size() / 1e3,
                 (unsigned long long)b->records, monoS() - t0);
    return reportUnread(unread, files.size(), "log files");
  }
  // The fleet: one page per kiosk, then the fleet page.
  std::vector<fw::log::FleetRow> rows;
  const std::string stem = fs::path(out).stem().string();
  for (const char* a : args) {
    fs::path dir(a);
    std::string name = fs::weakly_canonical(dir).filename().string();
    if (name.empty()) name = "kiosk";
    const std::vector<std::string> files = logsIn(dir);
    if (files.empty()) {
      std::fprintf(stderr, "backreach log: %s: no logs (*.log, *.log.N) in it\n", a);
      ++unread;
      continue;
    }
    auto b = std::make_unique<fw::log::ReportBuilder>(worst);
    size_t unread_here = 0;
    const bool any = readInto(*b, files, unread_here);
    if (unread_here) ++unread;  // a kiosk's page without some of its logs
    if (!any) continue;
    std::string safe = name;
    for (char& c : safe)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) c = '_';
    const std::string page_name = stem + "-" + safe + ".html";
    fw::log::KioskPage page;
    page.title = b->serial().empty() ? name : b->serial() + " (" + name + ")";
    page.fleet_href = fs::path(out).filename().string();
    findDumps(fs::weakly_canonical(dir), fs::weakly_canonical(page_dir), page.dumps);
    page.read_seconds = monoS() - t0;
    if (!writeText((page_dir / page_name).string(), fw::log::renderKioskHtml(*b, page))) return 1;
    rows.push_back(fw::log::fleetRow(*b, name, page_name));
    std::fprintf(stderr, "backreach log: %s: %llu records, %llu misses\n", name.c_str(), (unsigned long long)b->records,
                 (unsigned long long)b->misses);
  }
  if (rows.empty()) return 1;
  const size_t n = rows.size();
  const std::string html = fw::log::renderFleetHtml(std::move(rows), "Deadline misses: fleet of " + std::to_string(n));
  if (!writeText(out, html)) return 1;
  std::fprintf(stderr, "backreach log: wrote %s (%.0f kB) and %zu kiosk page(s) in %.2f s\n", out, html.size() / 1e3, n,
               monoS() - t0);
  return reportUnread(unread, args.size(), "kiosk folders");
}

}  // namespace

int cmdLog(int argc, char** argv) {
  Args a("log", argc, argv);
  uint32_t worst = 10;
  bool worst_given = false;
  bool csv = false;
  const char* html = nullptr;
  std::vector<const char*> files;
  CommonOptions opt;
  opt.accepts = CommonOptions::kJson;
  const int prc = parseOptions(a, opt, nullptr, kUsage, [&](const char* o) {
    bool ok = true;
    if (!std::strcmp(o, "--worst")) ok = worst_given = a.u32(o, worst, 0, 100000);
    else if (!std::strcmp(o, "--csv")) csv = true;
    else if (!std::strcmp(o, "--html")) ok = a.str(o, html);
    else if (o[0] == '-' && o[1]) ok = a.fail("unknown option '%s'", o);
    else files.push_back(o);
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  const bool json = opt.json;
  if (files.empty()) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  if (int(json) + int(csv) + int(html != nullptr) > 1) {
    std::fputs("backreach log: --json, --csv and --html are exclusive\n", stderr);
    return 2;
  }
  if (html) return htmlReport(html, files, worst_given ? std::min<uint32_t>(worst, 1000) : 20);
  std::vector<fw::log::LogScan> scans;
  size_t unread = 0;
  for (const char* f : files) {
    std::vector<uint8_t> bytes;
    fw::ErrorText err;
    if (fw::io::readFileBytes(f, &bytes, &err) != fw::Status::Ok) {
      std::fprintf(stderr, "backreach log: %s\n", err.text);
      ++unread;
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
  if (json) printJson(rv, identity(scans));
  else if (csv) printCsv(rv);
  else printText(rv, identity(scans));
  return reportUnread(unread, files.size(), "log files");
}

}  // namespace cli
