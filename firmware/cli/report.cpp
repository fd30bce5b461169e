#include "firmware/cli/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace cli {

void writeBox(Json& j, const char* key, const rt::HandBox& b) {
  j.beginObject(key);
  j.kv("centre", b.centre);
  j.beginArray("axes");
  for (const auto& a : b.axes) j.value(a);
  j.endArray();
  j.beginArray("extents");
  for (float e : b.extents) j.value(double(e));
  j.endArray();
  j.beginArray("spheres");
  for (const auto& c : b.sphere_centres) {
    j.beginObject();
    j.kv("centre", c);
    j.kv("radius", b.sphere_radius);
    j.endObject();
  }
  j.endArray();
  j.kv("points", b.points);
  j.endObject();
}

void writeCounts(Json& j, const rt::StageCounts& c) {
  j.beginObject("points");
  j.kv("input", c.input_pixels);
  j.kv("valid", c.valid);
  j.kv("amplitude", c.amplitude);
  j.kv("background", c.background);
  j.kv("cloud", c.cloud);
  j.kv("downsample_stride", c.downsample_stride);
  j.kv("inliers", c.inliers);
  j.kv("clusters", c.clusters);
  j.kv("small_clusters", c.small_clusters);
  j.kv("selected", c.selected);
  j.endObject();
}

void writeFrameHead(Json& j, const char* seq_key, const rt::FrameResult& r) {
  j.kv(seq_key, r.seq);
  j.kv("t_ms", double(r.t_capture_ns) * 1e-6);
  j.kv("state", rt::trackStateName(r.state));
  if (!r.detected) j.kv("reason", rt::noHandReasonName(r.reason));
  writeCounts(j, r.counts);
  writeRejected(j, r);
  if (r.hand) {
    writeBox(j, "box", r.box);
    writeBox(j, "box_display", r.box_display);
  }
}

void writeRejected(Json& j, const rt::FrameResult& r) {
  if (r.rejected_count == 0) return;
  j.beginArray("rejected");
  for (uint32_t i = 0; i < std::min(r.rejected_count, rt::kMaxRejected); ++i) {
    const rt::RejectedCluster& c = r.rejected[i];
    j.beginObject().kv("cluster", c.cluster).kv("points", c.points).kv("size_m", c.size_m).kv("range_m", c.range_m);
    j.kv("why", rt::rejectReasonName(c.why)).endObject();
  }
  j.endArray();
  if (r.rejected_count > rt::kMaxRejected) j.kv("rejected_more", r.rejected_count - rt::kMaxRejected);
}

void beginFrameTimes(Json& j, const rt::FrameResult& r) {
  j.beginObject("time_us");
  int64_t total = 0;
  for (int st = 0; st < rt::kStageCount; ++st) {
    j.kv(rt::stageName(uint8_t(st)), double(r.stage_ns[st]) * 1e-3);
    total += r.stage_ns[st];
  }
  j.kv("total", double(total) * 1e-3);
}

Counters& Counters::add(const Entry& e) {
  if (n_ < kMax) e_[n_++] = e;  // a table is written in the source: kMax is checked by its tests' output
  return *this;
}
Counters& Counters::u(uint8_t views, const char* key, const char* text, uint64_t v, const char* sep) {
  return add({views, Kind::U64, key, text, sep, v, 0, nullptr, 1});
}
Counters& Counters::scaled(uint8_t views, const char* key, const char* text, uint64_t v, double scale,
                           const char* sep) {
  return add({views, Kind::Scaled, key, text, sep, v, 0, nullptr, scale});
}
Counters& Counters::f(uint8_t views, const char* key, const char* text, double v, const char* sep) {
  return add({views, Kind::F64, key, text, sep, 0, v, nullptr, 1});
}
Counters& Counters::f(uint8_t views, const char* key, const char* text, double v, Unit unit, const char* sep) {
  return add({views, Kind::F64, key, text, sep, 0, v, nullptr, unit.scale});
}
Counters& Counters::s(uint8_t views, const char* key, const char* text, const char* v, const char* sep) {
  return add({views, Kind::Str, key, text, sep, 0, 0, v, 1});
}
Counters& Counters::b(uint8_t views, const char* key, bool v) {
  return add({views, Kind::Bool, key, nullptr, nullptr, v ? 1u : 0u, 0, nullptr, 1});
}

void Counters::writeJson(Json& j, uint8_t view, const char* object) const {
  if (object) j.beginObject(object);
  for (uint32_t i = 0; i < n_; ++i) {
    const Entry& e = e_[i];
    if (!(e.views & view) || !e.key) continue;
    switch (e.kind) {
      case Kind::U64:
      case Kind::Scaled: j.kv(e.key, e.u); break;
      case Kind::F64: j.kv(e.key, e.f); break;
      case Kind::Str: j.kv(e.key, e.s); break;
      case Kind::Bool: j.kv(e.key, e.u != 0); break;
    }
  }
  if (object) j.endObject();
}

void Counters::writeText(FILE* f, uint8_t view) const {
  bool first = true;
  for (uint32_t i = 0; i < n_; ++i) {
    const Entry& e = e_[i];
    if (!(e.views & view) || !e.text) continue;
    if (!first) std::fputs(e.sep, f);
    first = false;
    switch (e.kind) {
      case Kind::U64: std::fprintf(f, e.text, static_cast<unsigned long long>(e.u)); break;
      case Kind::Scaled: std::fprintf(f, e.text, double(e.u) * e.scale); break;
      case Kind::F64: std::fprintf(f, e.text, e.f * e.scale); break;
      case Kind::Str: std::fprintf(f, e.text, e.s); break;
      case Kind::Bool: std::fputs(e.text, f); break;
    }
  }
}

SummaryPart& Summary::add(SummaryPart::Place place, const char* name) {
  parts_.emplace_back();
  parts_.back().place = place;
  parts_.back().name = name;
  return parts_.back();
}

void Summary::writeText(FILE* f) const {
  for (const SummaryPart& p : parts_) {
    if (!p.text) continue;
    std::fputs(p.lead, f);
    p.rows.writeText(f, Counters::kText);
    std::fputs(p.tail, f);
    std::fputc('\n', f);
  }
}

void Summary::writeJson(Json& j) const {
  const SummaryPart* open = nullptr;  // the part whose object or array is open
  auto close = [&] {
    if (open && open->place == SummaryPart::kObject) j.endObject();
    if (open && open->place == SummaryPart::kArrayItem) j.endArray();
    open = nullptr;
  };
  for (const SummaryPart& p : parts_) {
    if (!p.json) continue;
    if (open && (p.place != open->place || std::strcmp(p.name, open->name) != 0)) close();
    if (p.place == SummaryPart::kTop) {
      p.rows.writeJson(j, Counters::kRunJson);
      continue;
    }
    if (!open) {
      if (p.place == SummaryPart::kObject) j.beginObject(p.name);
      else j.beginArray(p.name);
      open = &p;
    }
    if (p.place == SummaryPart::kArrayItem) j.beginObject();
    p.rows.writeJson(j, Counters::kRunJson);
    if (p.place == SummaryPart::kArrayItem) j.endObject();
  }
  close();
}

void StageTimes::add(const rt::FrameResult& r) {
  int64_t t = 0;
  for (int s = 0; s < rt::kStageCount; ++s) {
    ns_[s].push_back(r.stage_ns[s]);
    t += r.stage_ns[s];
  }
  total_.push_back(t);
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(std::ceil(p * double(v.size())) - (p > 0 ? 1 : 0)));
  return v[i];
}

namespace {
//! Nanosecond samples to a percentile in microseconds (0 when there are none).
double q(const std::vector<int64_t>& ns, double p) {
  if (ns.empty()) return 0;
  return percentile(std::vector<double>(ns.begin(), ns.end()), p) / 1000.0;
}
}  // namespace

double StageTimes::medianUs(int stage) const { return q(stage == rt::kStageCount ? total_ : ns_[stage], 0.5); }

void StageTimes::write(Json& j, const char* key) const {
  j.beginObject(key);
  for (int s = 0; s <= rt::kStageCount; ++s) {
    const auto& v = s == rt::kStageCount ? total_ : ns_[s];
    j.beginObject(s == rt::kStageCount ? "total" : rt::stageName(uint8_t(s)));
    j.kv("median", q(v, 0.5));
    j.kv("p99", q(v, 0.99));
    j.kv("max", q(v, 1.0));
    j.endObject();
  }
  j.endObject();
}

}  // namespace cli
