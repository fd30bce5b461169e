#include "firmware/log/html_report.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <ctime>

namespace fw::log {

// ---- Binning --------------------------------------------------------------------------------------------

uint32_t TimeHist::binOf(uint32_t us) {
  if (us < 16) return us;
  const uint32_t oct = static_cast<uint32_t>(std::bit_width(us)) - 1;  // 4..31
  const uint32_t sub = (us >> (oct - 4)) & 15u;
  return 16 + (oct - 4) * 16 + sub;
}
uint64_t TimeHist::lowerUs(uint32_t bin) {
  if (bin < 16) return bin;
  const uint32_t oct = (bin - 16) / 16 + 4, sub = (bin - 16) % 16;
  return uint64_t{16 + sub} << (oct - 4);
}
uint64_t TimeHist::upperUs(uint32_t bin) {
  if (bin < 16) return bin + 1;
  const uint32_t oct = (bin - 16) / 16 + 4, sub = (bin - 16) % 16;
  return uint64_t{17 + sub} << (oct - 4);
}
void TimeHist::add(uint32_t us) {
  ++n[binOf(us)];
  ++count;
  max_us = std::max(max_us, us);
}
uint32_t TimeHist::quantileUs(double q) const {
  if (count == 0) return 0;
  const double want = q * double(count);
  uint64_t seen = 0;
  for (uint32_t b = 0; b < kBins; ++b) {
    seen += n[b];
    if (double(seen) >= want && n[b]) {
      const uint64_t up = b < 16 ? b : upperUs(b) - 1;
      return static_cast<uint32_t>(std::min<uint64_t>(up, max_us));
    }
  }
  return max_us;
}

ReportBuilder::ReportBuilder(uint32_t worst_n) : worst_n_(worst_n) { worst.reserve(worst_n + 1); }

std::string ReportBuilder::stageName(uint32_t s) const {
  if (s < stage_count && !stage_names[s].empty()) return stage_names[s];
  if (s >= kMaxStages) return "none";
  char b[16];
  std::snprintf(b, sizeof b, "stage%u", s);
  return b;
}

uint8_t ReportBuilder::worstStage() const {
  uint8_t best = kNoStage;
  for (uint32_t s = 0; s < stage_count; ++s)
    if (blamed_misses[s] > 0 && (best == kNoStage || blamed_misses[s] > blamed_misses[best]))
      best = static_cast<uint8_t>(s);
  return best;
}

void ReportBuilder::beginFile(const char* path) {
  files.emplace_back();
  files.back().path = path;
  file_ = static_cast<uint32_t>(files.size() - 1);
}

void ReportBuilder::endFile(const LogScanner& s) {
  FileNote& f = files.back();
  f.header_ok = s.headerOk();
  f.version = s.headerOk() ? s.header().version : 0;
  f.records = s.records();
  f.events = s.events();
  f.bad_records = s.badRecords() + s.impossibleRecords();  // impossible records are damage too
  f.skipped_bytes = s.skippedBytes();
  f.trailing_bytes = s.trailingBytes();
  f.bytes = s.bytesFed();
  f.problems = s.problems();
  f.problems_left_out = s.problemsLeftOut();
}

void ReportBuilder::fileError(const char* path, const char* why) {
  files.emplace_back();
  files.back().path = path;
  files.back().read_error = why;
}

void ReportBuilder::onHeader(const LogHeader& h) {
  if (have_header) return;  // the first valid header names the stages
  have_header = true;
  stage_count = std::max<uint32_t>(stage_count, h.stage_count);
  period_ns = h.period_ns;
  for (uint32_t i = 0; i < h.stage_count && i < kMaxStages; ++i) {
    stage_names[i] = h.names[i].data();
    budget_us[i] = h.budget_us[i];
  }
}

void ReportBuilder::hour(int64_t wall_ns, bool miss, uint8_t event_kind) {
  if (records + event_records == 1 || wall_ns < first_wall_ns) first_wall_ns = wall_ns;
  last_wall_ns = std::max(last_wall_ns, wall_ns);
  const int64_t h = wall_ns >= 0 ? wall_ns / 3'600'000'000'000 : 0;
  auto it = hours.find(h);
  if (it == hours.end()) {
    if (hours.size() >= kMaxHours) {
      ++hours_left_out;
      return;
    }
    it = hours.emplace(h, HourBin{}).first;
  }
  ++it->second.records;
  if (miss) ++it->second.misses;
  if (event_kind && event_kind != EventRecord::kHourly) {
    ++it->second.events;
    if (event_kind < 8) it->second.kinds = static_cast<uint8_t>(it->second.kinds | (1u << event_kind));
  }
}

void ReportBuilder::closeBoot() {
  frames_closed_ += boot_frames_;
  boot_frames_ = 0;
  last_frame_ = 0;
}

void ReportBuilder::onRecord(const MissRecord& r) {
  ++records;
  const bool missed = r.flags & MissRecord::kMissed;
  if (missed) ++misses;
  hour(r.t_wall_ns, missed, 0);
  if (r.flags & MissRecord::kNoFrame) ++no_frame;
  dropped += r.dropped_before;
  skipped_periods += r.skipped_periods;
  stage_count = std::max<uint32_t>(stage_count, r.stage_count);
  // Frames run: records of one boot come in frame order; a number going back is a restart.
  if (!in_boot_ || r.frame < last_frame_) {
    if (in_boot_) closeBoot();
    in_boot_ = true;
    ++boots_;
  }
  last_frame_ = r.frame;
  boot_frames_ = std::max<uint64_t>(boot_frames_, r.frame + 1);
  if (r.blamed < kMaxStages) {
    ++blamed[r.blamed];
    if (missed) ++blamed_misses[r.blamed];
  } else if (missed) {
    ++unblamed;
  }
  for (uint32_t i = 0; i < r.stage_count && i < kMaxStages; ++i) {
    stage_hist[i].add(r.stage_us[i]);
    if (budget_us[i] && r.stage_us[i] > budget_us[i]) ++over_budget[i];
  }
  const int64_t ft = r.frameTimeUs();
  const uint32_t ftu = static_cast<uint32_t>(std::clamp<int64_t>(ft, 0, UINT32_MAX));
  frame_hist.add(ftu);
  // The worst N frames: a short sorted vector (slowest first).
  if (worst_n_ == 0) return;
  if (worst.size() == worst_n_ && worst.back().r.frameTimeUs() >= ft) return;
  WorstFrame w{r, file_};
  auto pos = std::upper_bound(worst.begin(), worst.end(), ft,
                              [](int64_t t, const WorstFrame& x) { return t > x.r.frameTimeUs(); });
  worst.insert(pos, w);
  if (worst.size() > worst_n_) worst.pop_back();
}

void ReportBuilder::onEvent(const EventRecord& e) {
  ++event_records;
  hour(e.t_wall_ns, false, e.kind);
  if (e.kind < event_counts.size()) {
    ++event_counts[e.kind];
    event_sums[e.kind] += e.count;
  }
  if (e.kind == EventRecord::kStart) {
    ++starts;
    if (e.flags & EventRecord::kAfterWatchdogReset) ++after_watchdog_reset;
    if (in_boot_) closeBoot();
    in_boot_ = true;
    ++boots_;
  } else if (e.kind == EventRecord::kStop) {
    ++stops;
  }
  if (e.kind == EventRecord::kStart || e.kind == EventRecord::kHourly) ++identity_records;
  if (in_boot_) boot_frames_ = std::max<uint64_t>(boot_frames_, e.frames);
  // Identity: the serial, versions and configuration hashes seen (few; capped).
  const std::string serial = e.serial.data();
  if (!serial.empty() && (serials.empty() || serials.back() != serial)) {
    auto it = std::find(serials.begin(), serials.end(), serial);
    if (it != serials.end()) serials.erase(it);
    if (serials.size() < kMaxIdentities) serials.push_back(serial);
  }
  const std::string version = e.firmware.data();
  if (!version.empty()) {
    auto it = std::find_if(versions.begin(), versions.end(), [&](const Version& v) { return v.name == version; });
    if (it != versions.end()) {
      it->first_wall_ns = std::min(it->first_wall_ns, e.t_wall_ns);
      it->last_wall_ns = std::max(it->last_wall_ns, e.t_wall_ns);
    } else if (versions.size() < kMaxIdentities) {
      versions.push_back({version, e.t_wall_ns, e.t_wall_ns});
    }
  }
  if (std::find(config_hashes.begin(), config_hashes.end(), e.config_hash) == config_hashes.end() &&
      config_hashes.size() < kMaxIdentities)
    config_hashes.push_back(e.config_hash);
  if (e.kind != EventRecord::kHourly && events.size() < kMaxEvents) events.push_back({e, file_});
}

// ---- Reading --------------------------------------------------------------------------------------------

Status streamLogFile(const char* path, LogScanner& scanner, void (*progress)(void*, uint64_t, uint64_t), void* ctx,
                     std::string* why) {
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (why) *why = std::string(path) + ": " + std::strerror(errno);
    return Status::IoError;
  }
  struct stat st {};
  const uint64_t total = fstat(fd, &st) == 0 ? static_cast<uint64_t>(st.st_size) : 0;
  std::vector<uint8_t> chunk(LogScanner::kChunkBytes);
  uint64_t done = 0;
  for (;;) {
    const ssize_t n = ::read(fd, chunk.data(), chunk.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      if (why) *why = std::string(path) + ": " + std::strerror(errno);
      ::close(fd);
      scanner.finish();
      return Status::IoError;
    }
    if (n == 0) break;
    scanner.feed(chunk.data(), static_cast<size_t>(n));
    done += static_cast<uint64_t>(n);
    if (progress) progress(ctx, done, total);
  }
  ::close(fd);
  scanner.finish();
  return Status::Ok;
}

// ---- Rendering helpers ----------------------------------------------------------------------------------
namespace {

class Out {
 public:
  explicit Out(std::string& s) : s_(s) {}
  __attribute__((format(printf, 2, 3))) Out& f(const char* fmt, ...) {
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    const int n = std::vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (n >= static_cast<int>(sizeof buf)) {
      std::string big(static_cast<size_t>(n) + 1, '\0');
      va_start(ap, fmt);
      std::vsnprintf(big.data(), big.size(), fmt, ap);
      va_end(ap);
      big.resize(static_cast<size_t>(n));
      s_ += big;
    } else if (n > 0) {
      s_.append(buf, static_cast<size_t>(n));
    }
    return *this;
  }
  Out& raw(const char* t) {
    s_ += t;
    return *this;
  }
  //! Text with &, <, >, " escaped.
  Out& text(const std::string& t) {
    for (char c : t) {
      switch (c) {
        case '&': s_ += "&amp;"; break;
        case '<': s_ += "&lt;"; break;
        case '>': s_ += "&gt;"; break;
        case '"': s_ += "&quot;"; break;
        default: s_ += c;
      }
    }
    return *this;
  }

 private:
  std::string& s_;
};

std::string esc(const std::string& t) {
  std::string s;
  Out(s).text(t);
  return s;
}

std::string utc(int64_t wall_ns, const char* fmt = "%Y-%m-%d %H:%M") {
  const time_t t = static_cast<time_t>(wall_ns / 1'000'000'000);
  tm g{};
  gmtime_r(&t, &g);
  char b[48];
  std::strftime(b, sizeof b, fmt, &g);
  return b;
}

std::string ms(double us) {
  char b[32];
  if (us < 1) std::snprintf(b, sizeof b, "0");
  else if (us < 1000) std::snprintf(b, sizeof b, "%.0f \u00b5s", us);
  else if (us < 10000) std::snprintf(b, sizeof b, "%.2f ms", us / 1000.0);
  else if (us < 1000) std::snprintf(b, sizeof b, "%.2f ms", us / 1000.0);
  else if (us < 100000) std::snprintf(b, sizeof b, "%.1f ms", us / 1000.0);
  else std::snprintf(b, sizeof b, "%.0f ms", us / 1000.0);
  return b;
}

const char* const kStyle =
    "body{font:14px/1.4 'DejaVu Sans',Arial,sans-serif;margin:24px;color:#222;max-width:1250px}"
    "h1{font-size:22px;margin:0 0 8px}h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #ccc}"
    "table{border-collapse:collapse;margin:6px 0}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right;white-space:nowrap}"
    "th{background:#f2f2f2}td.l,th.l{text-align:left}.over{background:#fdd}.bad{color:#b00;font-weight:bold}"
    ".ok{color:#070}.note{color:#555;font-size:12px}svg{display:block;margin:4px 0}"
    ".small{display:inline-block;vertical-align:top;margin:0 10px 10px 0}"
    "svg text{font:11px 'DejaVu Sans',Arial,sans-serif;fill:#333}";

// Colours of the event kinds on the timeline.
const char* eventColour(uint8_t kind) {
  switch (kind) {
    case EventRecord::kStart: return "#2a8f2a";
    case EventRecord::kKicksWithheld: return "#e07b00";
    case EventRecord::kCameraLost: return "#1f5fbf";
    case EventRecord::kCameraBack: return "#6aa6ff";
    case EventRecord::kStop: return "#777";
    default: return "#000";
  }
}

// A histogram drawn on a log time axis from `lo_us` to `hi_us`, bars on a log count scale, with a vertical
// line at `mark_us` (the budget or the deadline).
void histSvg(Out& o, const TimeHist& h, uint32_t mark_us, const char* mark_label, int w, int ht,
             const char* css_class) {
  const int left = 36, right = 26, top = 14, bottom = 20;
  const int pw = w - left - right, ph = ht - top - bottom;
  o.f("<svg class=\"%s\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">", css_class, w, ht, w, ht);
  o.f("<rect x=\"%d\" y=\"%d\" width=\"%d\" height=\"%d\" fill=\"#fafafa\" stroke=\"#ccc\"/>", left, top, pw, ph);
  if (h.count == 0) {
    o.f("<text x=\"%d\" y=\"%d\">no samples</text></svg>", left + 8, top + ph / 2);
    return;
  }
  // Range: whole decades around the data and the mark.
  double lo = 1e300, hi = 0;
  for (uint32_t b = 0; b < TimeHist::kBins; ++b)
    if (h.n[b]) {
      lo = std::min(lo, double(std::max<uint64_t>(TimeHist::lowerUs(b), 1)));
      hi = std::max(hi, double(TimeHist::upperUs(b)));
    }
  if (mark_us) {
    lo = std::min(lo, double(mark_us));
    hi = std::max(hi, double(mark_us) * 1.1);
  }
  const double llo = std::floor(std::log10(lo)), lhi = std::max(llo + 1, std::ceil(std::log10(hi)));
  auto x = [&](double us) { return left + pw * (std::log10(std::max(us, 1.0)) - llo) / (lhi - llo); };
  // Display bins: quarter octaves (4 fine bins each) so that the SVG stays small.
  uint64_t peak = 1;
  std::array<uint64_t, TimeHist::kBins / 4 + 1> d{};
  for (uint32_t b = 0; b < TimeHist::kBins; ++b) d[b / 4] += h.n[b];
  for (uint64_t c : d) peak = std::max(peak, c);
  const double lpeak = std::log10(double(peak) + 1);
  for (uint32_t g = 0; g < d.size(); ++g) {
    if (!d[g]) continue;
    const uint32_t b0 = g * 4, b1 = std::min<uint32_t>(g * 4 + 3, TimeHist::kBins - 1);
    const double x0 = x(double(std::max<uint64_t>(TimeHist::lowerUs(b0), 1))), x1 = x(double(TimeHist::upperUs(b1)));
    const double bh = std::max(1.0, ph * std::log10(double(d[g]) + 1) / lpeak);
    const bool over = mark_us && TimeHist::lowerUs(b0) >= mark_us;
    o.f("<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" fill=\"%s\"><title>%s to %s: %llu</title></rect>",
        x0, top + ph - bh, std::max(1.0, x1 - x0 - 0.5), bh, over ? "#d33" : "#4a7fc0",
        ms(double(TimeHist::lowerUs(b0))).c_str(), ms(double(TimeHist::upperUs(b1))).c_str(),
        static_cast<unsigned long long>(d[g]));
  }
  for (double dec = llo; dec <= lhi; dec += 1) {
    const double us = std::pow(10.0, dec);
    const double xx = x(us);
    o.f("<line x1=\"%.1f\" y1=\"%d\" x2=\"%.1f\" y2=\"%d\" stroke=\"#bbb\"/>", xx, top + ph, xx, top + ph + 4);
    o.f("<text x=\"%.1f\" y=\"%d\" text-anchor=\"middle\">%s</text>", xx, ht - 4, ms(us).c_str());
  }
  o.f("<text x=\"2\" y=\"%d\">%llu</text><text x=\"2\" y=\"%d\">0</text>", top + 9,
      static_cast<unsigned long long>(peak), top + ph);
  if (mark_us) {
    const double xm = x(double(mark_us));
    o.f("<line class=\"mark\" x1=\"%.1f\" y1=\"%d\" x2=\"%.1f\" y2=\"%d\" stroke=\"#c00\" stroke-width=\"2\" stroke-dasharray=\"4 3\"/>",
        xm, top - 2, xm, top + ph);
    o.f("<text x=\"%.1f\" y=\"%d\" fill=\"#c00\">%s %s</text>", std::min(xm + 3, double(w - 90)), top - 3, mark_label,
        ms(double(mark_us)).c_str());
  }
  o.raw("</svg>");
}

struct TimelineBin {
  uint32_t records = 0, misses = 0, events = 0;
  uint8_t kinds = 0;
};

// Misses per bin over the span, bins of whole hours (at most `max_bins`).
std::vector<TimelineBin> binHours(const ReportBuilder& b, size_t max_bins, int64_t* first_hour,
                                  int64_t* hours_per_bin) {
  std::vector<TimelineBin> out;
  if (b.hours.empty()) return out;
  const int64_t h0 = b.hours.begin()->first, h1 = b.hours.rbegin()->first;
  const int64_t span = h1 - h0 + 1;
  const int64_t per =
      std::max<int64_t>(1, (span + static_cast<int64_t>(max_bins) - 1) / static_cast<int64_t>(max_bins));
  out.resize(static_cast<size_t>((span + per - 1) / per));
  for (const auto& [h, hb] : b.hours) {
    TimelineBin& t = out[static_cast<size_t>((h - h0) / per)];
    t.records += hb.records;
    t.misses += hb.misses;
    t.events += hb.events;
    t.kinds = static_cast<uint8_t>(t.kinds | hb.kinds);
  }
  *first_hour = h0;
  *hours_per_bin = per;
  return out;
}

void timelineSvg(Out& o, const ReportBuilder& b) {
  int64_t h0 = 0, per = 1;
  const std::vector<TimelineBin> bins = binHours(b, 720, &h0, &per);
  const int w = 1000, ht = 190, left = 44, right = 10, top = 22, bottom = 34;
  const int pw = w - left - right, ph = ht - top - bottom;
  o.f("<svg id=\"timeline-svg\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">", w, ht, w, ht);
  o.f("<rect x=\"%d\" y=\"%d\" width=\"%d\" height=\"%d\" fill=\"#fff\" stroke=\"#ccc\"/>", left, top, pw, ph);
  if (bins.empty()) {
    o.f("<text x=\"%d\" y=\"%d\">no records</text></svg>", left + 8, top + ph / 2);
    return;
  }
  uint32_t peak = 1;
  for (const TimelineBin& t : bins) peak = std::max(peak, t.misses);
  const double bw = double(pw) / double(bins.size());
  const bool identity = b.identity_records > 0;
  for (size_t i = 0; i < bins.size(); ++i) {
    const TimelineBin& t = bins[i];
    const double x = left + bw * double(i);
    const int64_t hs = (h0 + static_cast<int64_t>(i) * per) * 3'600'000'000'000;
    if (t.records == 0) {
      o.f("<rect class=\"off\" x=\"%.1f\" y=\"%d\" width=\"%.2f\" height=\"%d\" fill=\"#e4e4e4\"><title>%s UTC: no records (%s)</title></rect>",
          x, top, bw, ph, utc(hs).c_str(), identity ? "kiosk off" : "off, or on without a miss");
      continue;
    }
    if (t.misses) {
      const double bh = std::max(1.0, ph * double(t.misses) / double(peak));
      o.f("<rect class=\"miss\" x=\"%.1f\" y=\"%.1f\" width=\"%.2f\" height=\"%.1f\" fill=\"#d33\"><title>%s UTC: %u misses</title></rect>",
          x, top + ph - bh, std::max(0.8, bw - 0.3), bh, utc(hs).c_str(), t.misses);
    }
    for (uint8_t k = 1; k < 8; ++k) {
      if (!(t.kinds & (1u << k))) continue;
      const int row = k == EventRecord::kStart           ? 0
                      : k == EventRecord::kKicksWithheld ? 1
                      : k == EventRecord::kStop          ? 0
                                                         : 2;
      o.f("<circle class=\"event\" cx=\"%.1f\" cy=\"%d\" r=\"3.5\" fill=\"%s\"><title>%s UTC: %s</title></circle>",
          x + bw / 2, top + 6 + row * 8, eventColour(k), utc(hs).c_str(), eventKindName(k));
    }
  }
  // Firmware versions: where each was first seen (an update), dashed.
  for (size_t v = 1; v < b.versions.size(); ++v) {
    const double hx = double(b.versions[v].first_wall_ns / 3'600'000'000'000 - h0) / double(per);
    const double x = left + bw * hx;
    o.f("<line x1=\"%.1f\" y1=\"%d\" x2=\"%.1f\" y2=\"%d\" stroke=\"#7a3fbf\" stroke-dasharray=\"5 3\"/>", x, top, x,
        top + ph);
    o.f("<text x=\"%.1f\" y=\"%d\" fill=\"#7a3fbf\">firmware %s</text>", x + 3, top - 6,
        esc(b.versions[v].name).c_str());
  }
  // Axes: the peak, and about eight time labels.
  o.f("<text x=\"4\" y=\"%d\">%u</text><text x=\"4\" y=\"%d\">0</text>", top + 10, peak, top + ph);
  const size_t ticks = std::min<size_t>(8, bins.size());
  for (size_t k = 0; k < ticks; ++k) {
    const size_t i = ticks > 1 ? k * (bins.size() - 1) / (ticks - 1) : 0;
    const double x = left + bw * (double(i) + 0.5);
    const int64_t hs = (h0 + static_cast<int64_t>(i) * per) * 3'600'000'000'000;
    o.f("<line x1=\"%.1f\" y1=\"%d\" x2=\"%.1f\" y2=\"%d\" stroke=\"#999\"/>", x, top + ph, x, top + ph + 4);
    o.f("<text x=\"%.1f\" y=\"%d\" text-anchor=\"middle\">%s</text>", x, top + ph + 16,
        utc(hs, per >= 24 ? "%Y-%m-%d" : "%m-%d %H:00").c_str());
  }
  o.f("<text x=\"%d\" y=\"%d\">misses per %lld h (UTC); grey: no records%s</text>", left, ht - 3,
      static_cast<long long>(per), identity ? " (the kiosk was off)" : "");
  o.raw("</svg>");
}

void sparkSvg(Out& o, const std::vector<uint32_t>& v) {
  const int w = 140, h = 26;
  o.f("<svg class=\"spark\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">", w, h, w, h);
  uint32_t peak = 1;
  for (uint32_t c : v) peak = std::max(peak, c);
  if (!v.empty()) {
    o.raw("<polyline fill=\"none\" stroke=\"#d33\" stroke-width=\"1.5\" points=\"");
    for (size_t i = 0; i < v.size(); ++i)
      o.f("%.1f,%.1f ", v.size() > 1 ? 2.0 + double(w - 4) * double(i) / double(v.size() - 1) : w / 2.0,
          double(h - 2) - double(h - 4) * double(v[i]) / double(peak));
    o.raw("\"/>");
  }
  o.raw("</svg>");
}

std::string pct(double x) {
  char b[32];
  if (x == 0) std::snprintf(b, sizeof b, "0%%");
  else if (x < 0.001) std::snprintf(b, sizeof b, "%.4f%%", x * 100);
  else std::snprintf(b, sizeof b, "%.2f%%", x * 100);
  return b;
}

}  // namespace

// ---- The kiosk page -------------------------------------------------------------------------------------

std::string renderKioskHtml(const ReportBuilder& b, const KioskPage& page) {
  std::string s;
  s.reserve(64 * 1024);
  Out o(s);
  o.raw("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>Deadline misses: ");
  o.text(page.title).raw("</title><style>").raw(kStyle).raw("</style></head><body>\n");
  if (!page.fleet_href.empty()) o.raw("<p><a href=\"").text(page.fleet_href).raw("\">&larr; fleet</a></p>");
  o.raw("<h1>Deadline misses: ").text(page.title).raw("</h1>\n");

  // Identity and totals.
  const uint64_t frames = b.framesRun();
  o.raw("<section id=\"summary\"><table>");
  o.raw("<tr><th class=\"l\">kiosk serial</th><td class=\"l\">");
  if (b.serials.empty()) o.raw("not in the records (a log without identity records)");
  for (size_t i = 0; i < b.serials.size(); ++i) o.raw(i ? ", " : "").text(b.serials[i]);
  o.raw("</td></tr><tr><th class=\"l\">firmware</th><td class=\"l\">");
  if (b.versions.empty()) o.raw("not in the records");
  for (size_t i = 0; i < b.versions.size(); ++i)
    o.raw(i ? "; " : "")
        .text(b.versions[i].name)
        .f(" (%s to %s)", utc(b.versions[i].first_wall_ns).c_str(), utc(b.versions[i].last_wall_ns).c_str());
  o.raw("</td></tr><tr><th class=\"l\">configuration hash</th><td class=\"l\">");
  if (b.config_hashes.empty()) o.raw("not in the records");
  for (size_t i = 0; i < b.config_hashes.size(); ++i)
    o.f("%s%016llx", i ? ", " : "", static_cast<unsigned long long>(b.config_hashes[i]));
  o.raw("</td></tr>");
  o.f("<tr><th class=\"l\">files</th><td class=\"l\">%zu</td></tr>", b.files.size());
  if (b.records + b.event_records)
    o.f("<tr><th class=\"l\">span (UTC)</th><td class=\"l\">%s to %s</td></tr>", utc(b.first_wall_ns).c_str(),
        utc(b.last_wall_ns).c_str());
  o.f("<tr><th class=\"l\">records</th><td class=\"l\">%llu (deadline misses %llu, stage overruns in time %llu, no sensor frame %llu)</td></tr>",
      (unsigned long long)b.records, (unsigned long long)b.misses, (unsigned long long)(b.records - b.misses),
      (unsigned long long)b.no_frame);
  o.f("<tr><th class=\"l\">frames run</th><td class=\"l\">%llu%s; miss rate %s</td></tr>", (unsigned long long)frames,
      b.identity_records ? " (from the identity records)" : " (at least: from the records' frame numbers)",
      frames ? pct(double(b.misses) / double(frames)).c_str() : "unknown");
  o.f("<tr><th class=\"l\">frame period</th><td class=\"l\">%.1f ms</td></tr>", b.period_ns / 1e6);
  o.f("<tr><th class=\"l\">lost</th><td class=\"l\">records dropped by a full ring %llu; periods skipped after misses %llu</td></tr>",
      (unsigned long long)b.dropped, (unsigned long long)b.skipped_periods);
  o.raw("</table></section>\n");

  // Damage, stated plainly.
  o.raw("<section id=\"damage\"><h2>Damage</h2>");
  uint64_t bad = 0, skipped = 0, trailing = 0, unreadable = 0, no_header = 0;
  for (const FileNote& f : b.files) {
    bad += f.bad_records;
    skipped += f.skipped_bytes;
    trailing += f.trailing_bytes;
    if (!f.read_error.empty()) ++unreadable;
    else if (!f.header_ok) ++no_header;
  }
  if (!bad && !trailing && !unreadable && !no_header) {
    o.raw("<p class=\"ok\">No damage: every file read whole, every record passed its checksum.</p>");
  } else {
    o.raw("<p class=\"bad\">This log is damaged:");
    if (bad)
      o.f(" %llu bad record(s) skipped (%llu bytes unreadable; the reader resynchronised after each run).",
          (unsigned long long)bad, (unsigned long long)skipped);
    if (trailing)
      o.f(" %llu trailing byte(s) of an incomplete record (the file was cut, or the kiosk lost power mid-write).",
          (unsigned long long)trailing);
    if (no_header)
      o.f(" %llu file(s) without a valid header (stage names and budgets unknown for them).",
          (unsigned long long)no_header);
    if (unreadable) o.f(" %llu file(s) could not be read.", (unsigned long long)unreadable);
    o.raw(" Everything else below was read from the whole records.</p>");
  }
  o.raw(
      "<table><tr><th class=\"l\">file</th><th>bytes</th><th>version</th><th>records</th><th>events</th><th>bad records</th><th>trailing bytes</th><th class=\"l\">problems</th></tr>");
  for (const FileNote& f : b.files) {
    o.raw("<tr><td class=\"l\">").text(f.path).raw("</td>");
    if (!f.read_error.empty()) {
      o.raw("<td colspan=\"6\"></td><td class=\"l bad\">").text(f.read_error).raw("</td></tr>");
      continue;
    }
    o.f("<td>%llu</td><td>%s</td><td>%llu</td><td>%llu</td><td%s>%llu</td><td%s>%llu</td><td class=\"l\">",
        (unsigned long long)f.bytes, f.header_ok ? (f.version >= 2 ? "2" : "1 (no identity)") : "no header",
        (unsigned long long)f.records, (unsigned long long)f.events, f.bad_records ? " class=\"bad\"" : "",
        (unsigned long long)f.bad_records, f.trailing_bytes ? " class=\"bad\"" : "",
        (unsigned long long)f.trailing_bytes);
    for (size_t i = 0; i < f.problems.size(); ++i) o.raw(i ? "<br>" : "").text(f.problems[i]);
    if (f.problems_left_out) o.f("<br>... and %llu more", (unsigned long long)f.problems_left_out);
    o.raw("</td></tr>");
  }
  o.raw("</table></section>\n");

  // The timeline.
  o.raw("<section id=\"timeline\"><h2>Misses per hour</h2>");
  timelineSvg(o, b);
  o.raw(
      "<p class=\"note\">Red: deadline misses. Dots: <span style=\"color:#2a8f2a\">&#9679; start</span> "
      "<span style=\"color:#e07b00\">&#9679; watchdog kicks withheld</span> <span style=\"color:#1f5fbf\">&#9679; camera lost</span> "
      "<span style=\"color:#6aa6ff\">&#9679; camera back</span> <span style=\"color:#777\">&#9679; stop</span>. "
      "Dashed purple: a firmware version first seen.");
  if (!b.identity_records)
    o.raw(
        " This log has no identity records (an older firmware wrote it): an hour without a miss cannot be told from an hour the kiosk was off.");
  if (b.hours_left_out)
    o.f(" %llu records lay beyond %zu distinct hours and are not on the timeline.",
        (unsigned long long)b.hours_left_out, ReportBuilder::kMaxHours);
  o.raw("</p></section>\n");

  // Health events.
  o.raw("<section id=\"health\"><h2>Health events</h2>");
  if (!b.event_records) {
    o.raw(
        "<p>This log holds no event records: the firmware that wrote it (log version 1) did not log restarts, watchdog kicks "
        "withheld or camera reconnects. Look in the journal for them.</p>");
  } else {
    o.f("<p>Starts %llu (restarts %llu, %llu after a watchdog reset); clean stops %llu; watchdog kicks withheld in %llu record(s) "
        "(%llu checks); camera lost %llu time(s), back %llu time(s).</p>",
        (unsigned long long)b.starts, (unsigned long long)(b.starts ? b.starts - 1 : 0),
        (unsigned long long)b.after_watchdog_reset, (unsigned long long)b.stops,
        (unsigned long long)b.event_counts[EventRecord::kKicksWithheld],
        (unsigned long long)b.event_sums[EventRecord::kKicksWithheld],
        (unsigned long long)b.event_sums[EventRecord::kCameraLost],
        (unsigned long long)b.event_sums[EventRecord::kCameraBack]);
    if (!b.events.empty()) {
      o.raw(
          "<table><tr><th class=\"l\">time (UTC)</th><th class=\"l\">event</th><th>count</th><th>frames run</th><th class=\"l\">firmware</th></tr>");
      size_t shown = 0;
      for (const EventNote& n : b.events) {
        if (++shown > 50) break;
        o.f("<tr><td class=\"l\">%s</td><td class=\"l\">%s%s</td><td>%u</td><td>%llu</td><td class=\"l\">",
            utc(n.e.t_wall_ns, "%Y-%m-%d %H:%M:%S").c_str(), eventKindName(n.e.kind),
            (n.e.flags & EventRecord::kAfterWatchdogReset) ? " (after a watchdog reset)" : "", n.e.count,
            (unsigned long long)n.e.frames);
        o.text(n.e.firmware.data()).raw("</td></tr>");
      }
      o.raw("</table>");
      if (b.events.size() > 50) o.f("<p class=\"note\">The first 50 of %zu events listed.</p>", b.events.size());
    }
  }
  o.raw("</section>\n");

  // Blame per stage, most blamed first.
  o.raw(
      "<section id=\"blame\"><h2>Blame per stage</h2><p class=\"note\">A miss is blamed on the stage with the largest overrun "
      "of its budget; a miss with no stage over budget lost its slack to wake-up or preemption.</p>");
  {
    struct Row {
      std::string name;
      uint64_t misses, records;
    };
    std::vector<Row> rows;
    for (uint32_t i = 0; i < b.stage_count; ++i)
      if (b.blamed[i] || b.blamed_misses[i]) rows.push_back({b.stageName(i), b.blamed_misses[i], b.blamed[i]});
    if (b.unblamed) rows.push_back({"(no stage)", b.unblamed, b.unblamed});
    std::stable_sort(rows.begin(), rows.end(), [](const Row& x, const Row& y) {
      return x.misses != y.misses ? x.misses > y.misses : x.records > y.records;
    });
    uint64_t peak = 1;
    for (const Row& r : rows) peak = std::max(peak, std::max(r.misses, r.records));
    const int w = 760, rowh = 22, left = 110;
    const int ht = std::max<int>(30, static_cast<int>(rows.size()) * rowh + 8);
    o.f("<svg id=\"blame-svg\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">", w, ht, w, ht);
    if (rows.empty()) o.raw("<text x=\"8\" y=\"18\">nothing blamed</text>");
    for (size_t i = 0; i < rows.size(); ++i) {
      const Row& r = rows[i];
      const int y = 4 + static_cast<int>(i) * rowh;
      const double bw = (w - left - 270) * double(r.misses) / double(peak);
      const double rw = (w - left - 270) * double(r.records) / double(peak);
      o.raw("<g class=\"blame-bar\" data-stage=\"").text(r.name).raw("\">");
      o.f("<text x=\"%d\" y=\"%d\" text-anchor=\"end\">%s</text>", left - 6, y + 14, esc(r.name).c_str());
      o.f("<rect x=\"%d\" y=\"%d\" width=\"%.1f\" height=\"16\" fill=\"#f3c0c0\"/>", left, y + 1, rw);
      o.f("<rect x=\"%d\" y=\"%d\" width=\"%.1f\" height=\"16\" fill=\"#d33\"/>", left, y + 1, bw);
      o.f("<text x=\"%.1f\" y=\"%d\">%llu misses (%s) / %llu records</text></g>", left + std::max(bw, rw) + 6, y + 14,
          (unsigned long long)r.misses, pct(b.misses ? double(r.misses) / double(b.misses) : 0).c_str(),
          (unsigned long long)r.records);
    }
    o.raw(
        "</svg><p class=\"note\">Dark: misses blamed on the stage; light: every record blamed on it (misses and overruns in time).</p>");
  }
  o.raw("</section>\n");

  // Frame time.
  o.raw("<section id=\"frame-time\"><h2>Frame time of the recorded frames</h2>");
  histSvg(o, b.frame_hist, static_cast<uint32_t>(b.period_ns / 1000), "deadline", 760, 180, "frame-hist");
  o.raw(
      "<p class=\"note\">Release to end, log time axis, log count axis; red bars lie beyond the deadline. The log records only frames "
      "that missed or had a stage over budget.</p></section>\n");

  // Stage times against budgets.
  o.raw("<section id=\"stage-times\"><h2>Stage times against their budgets</h2>");
  for (uint32_t i = 0; i < b.stage_count; ++i) {
    o.raw("<div class=\"small\"><b>")
        .text(b.stageName(i))
        .f("</b> <span class=\"note\">budget %s, over it %llu</span>", ms(b.budget_us[i]).c_str(),
           (unsigned long long)b.over_budget[i]);
    histSvg(o, b.stage_hist[i], b.budget_us[i], "budget", 320, 110, "stage-hist");
    o.raw("</div>");
  }
  o.raw("</section>\n");

  // Quantiles.
  o.raw(
      "<section id=\"percentiles\"><h2>p50, p99, max</h2><table><tr><th class=\"l\">of the recorded frames</th><th>budget</th><th>p50</th>"
      "<th>p99</th><th>max</th><th>over budget</th><th>blamed misses</th></tr>");
  for (uint32_t i = 0; i < b.stage_count; ++i) {
    const TimeHist& h = b.stage_hist[i];
    o.raw("<tr><td class=\"l\">").text(b.stageName(i)).raw("</td>");
    o.f("<td>%s</td><td>%s</td><td%s>%s</td><td%s>%s</td><td>%llu</td><td>%llu</td></tr>", ms(b.budget_us[i]).c_str(),
        ms(h.quantileUs(0.5)).c_str(), h.quantileUs(0.99) > b.budget_us[i] && b.budget_us[i] ? " class=\"over\"" : "",
        ms(h.quantileUs(0.99)).c_str(), h.max_us > b.budget_us[i] && b.budget_us[i] ? " class=\"over\"" : "",
        ms(h.max_us).c_str(), (unsigned long long)b.over_budget[i], (unsigned long long)b.blamed_misses[i]);
  }
  o.f("<tr><th class=\"l\">frame (release to end)</th><td>%s</td><td>%s</td><td>%s</td><td>%s</td><td>%llu</td><td>%llu</td></tr>",
      ms(b.period_ns / 1000.0).c_str(), ms(b.frame_hist.quantileUs(0.5)).c_str(),
      ms(b.frame_hist.quantileUs(0.99)).c_str(), ms(b.frame_hist.max_us).c_str(), (unsigned long long)b.misses,
      (unsigned long long)b.misses);
  o.raw("</table><p class=\"note\">p50 and p99 to within one histogram bin (about 6%); max exact.</p></section>\n");

  // The worst frames.
  o.f("<section id=\"worst\"><h2>The worst %zu frames</h2><table><tr><th>#</th><th>frame</th><th class=\"l\">time (UTC)</th>"
      "<th>frame time</th><th class=\"l\">blamed</th>",
      b.worst.size());
  for (uint32_t i = 0; i < b.stage_count; ++i) o.raw("<th>").text(b.stageName(i)).raw("</th>");
  o.raw("<th class=\"l\">black box</th></tr>");
  for (size_t k = 0; k < b.worst.size(); ++k) {
    const MissRecord& r = b.worst[k].r;
    o.f("<tr><td>%zu</td><td>%llu</td><td class=\"l\">%s</td><td%s>%s</td><td class=\"l\">", k + 1,
        (unsigned long long)r.frame, utc(r.t_wall_ns, "%Y-%m-%d %H:%M:%S").c_str(),
        (r.flags & MissRecord::kMissed) ? " class=\"over\"" : "", ms(double(r.frameTimeUs())).c_str());
    o.text(r.blamed < kMaxStages ? b.stageName(r.blamed) : std::string("none")).raw("</td>");
    for (uint32_t i = 0; i < b.stage_count; ++i) {
      const uint32_t us = i < r.stage_count ? r.stage_us[i] : 0;
      o.f("<td%s>%s</td>", b.budget_us[i] && us > b.budget_us[i] ? " class=\"over\"" : "", ms(us).c_str());
    }
    // The dump whose frames include this one (nearest trigger first).
    const DumpRef* best = nullptr;
    for (const DumpRef& d : page.dumps)
      if (r.frame >= d.first && r.frame <= d.last &&
          (!best || (r.frame > d.trigger ? r.frame - d.trigger : d.trigger - r.frame) <
                        (r.frame > best->trigger ? r.frame - best->trigger : best->trigger - r.frame)))
        best = &d;
    o.raw("<td class=\"l\">");
    if (best) o.raw("<a class=\"dump\" href=\"").text(best->href).raw("\">").text(best->href).raw("</a>");
    else o.raw("&mdash;");
    o.raw("</td></tr>");
  }
  o.raw("</table>");
  if (page.dumps.empty()) o.raw("<p class=\"note\">No black-box dumps (blackbox-NNN.brec) beside the log.</p>");
  else
    o.f("<p class=\"note\">%zu black-box dump(s) beside the log; a frame links to the dump whose frames include it "
        "(replay it: backreach replay DUMP).</p>",
        page.dumps.size());
  o.raw("</section>\n");
  o.f("<p class=\"note\">Made by backreach log --html from %llu records and %llu event records in %.2f s.</p>",
      (unsigned long long)b.records, (unsigned long long)b.event_records, page.read_seconds);
  o.raw("</body></html>\n");
  return s;
}

// ---- The fleet page -------------------------------------------------------------------------------------

FleetRow fleetRow(const ReportBuilder& b, const std::string& name, const std::string& href) {
  FleetRow r;
  r.name = name;
  r.href = href;
  r.serial = b.serial();
  r.identity_from_records = !r.serial.empty();
  if (r.serial.empty()) r.serial = name;
  for (const auto& v : b.versions) r.versions.push_back(v.name);
  r.records = b.records;
  r.misses = b.misses;
  r.frames = b.framesRun();
  r.miss_rate = r.frames ? double(b.misses) / double(r.frames) : (b.misses ? 1.0 : 0.0);
  const uint8_t ws = b.worstStage();
  r.worst_stage = ws == kNoStage ? (b.unblamed ? "(no stage)" : "none") : b.stageName(ws);
  r.first_wall_ns = b.first_wall_ns;
  r.last_wall_ns = b.last_wall_ns;
  for (const FileNote& f : b.files) {
    r.bad_records += f.bad_records;
    r.trailing_bytes += f.trailing_bytes;
  }
  r.files = b.files.size();
  r.health_events = b.event_sums[EventRecord::kKicksWithheld] + b.event_sums[EventRecord::kCameraLost] +
                    (b.starts ? b.starts - 1 : 0);
  int64_t h0 = 0, per = 1;
  for (const TimelineBin& t : binHours(b, 48, &h0, &per)) r.spark.push_back(t.misses);
  return r;
}

std::string renderFleetHtml(std::vector<FleetRow> rows, const std::string& title) {
  std::stable_sort(rows.begin(), rows.end(), [](const FleetRow& a, const FleetRow& b) {
    return a.miss_rate != b.miss_rate ? a.miss_rate > b.miss_rate : a.misses > b.misses;
  });
  std::string s;
  Out o(s);
  o.raw("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>")
      .text(title)
      .raw("</title><style>")
      .raw(kStyle);
  o.raw("</style></head><body>\n<h1>")
      .text(title)
      .f("</h1><p>%zu kiosk(s), worst first (misses per frame run).</p>\n", rows.size());
  o.raw(
      "<section id=\"fleet\"><table><tr><th>#</th><th class=\"l\">kiosk</th><th class=\"l\">serial</th><th class=\"l\">firmware</th>"
      "<th class=\"l\">span (UTC)</th><th>frames run</th><th>misses</th><th>miss rate</th><th class=\"l\">worst stage</th>"
      "<th>health events</th><th>damage</th><th class=\"l\">misses over the span</th></tr>");
  for (size_t i = 0; i < rows.size(); ++i) {
    const FleetRow& r = rows[i];
    o.f("<tr class=\"kiosk\"><td>%zu</td><td class=\"l\"><a href=\"", i + 1);
    o.text(r.href).raw("\">").text(r.name).raw("</a></td><td class=\"l\">").text(r.serial);
    if (!r.identity_from_records) o.raw(" <span class=\"note\">(folder name)</span>");
    o.raw("</td><td class=\"l\">");
    if (r.versions.empty()) o.raw("<span class=\"note\">not recorded</span>");
    for (size_t v = 0; v < r.versions.size(); ++v) o.raw(v ? ", " : "").text(r.versions[v]);
    o.raw("</td><td class=\"l\">");
    if (r.records || r.first_wall_ns) o.f("%s to %s", utc(r.first_wall_ns).c_str(), utc(r.last_wall_ns).c_str());
    o.f("</td><td>%llu</td><td>%llu</td><td>%s</td><td class=\"l\">", (unsigned long long)r.frames,
        (unsigned long long)r.misses, pct(r.miss_rate).c_str());
    o.text(r.worst_stage).f("</td><td>%llu</td>", (unsigned long long)r.health_events);
    if (r.bad_records || r.trailing_bytes)
      o.f("<td class=\"bad\">%llu bad, %llu cut bytes</td>", (unsigned long long)r.bad_records,
          (unsigned long long)r.trailing_bytes);
    else o.raw("<td class=\"ok\">none</td>");
    o.raw("<td class=\"l\">");
    sparkSvg(o, r.spark);
    o.raw("</td></tr>\n");
  }
  o.raw(
      "</table></section><p class=\"note\">Made by backreach log --html. Each kiosk's page holds its timeline, blame, "
      "histograms and worst frames.</p></body></html>\n");
  return s;
}

}  // namespace fw::log
