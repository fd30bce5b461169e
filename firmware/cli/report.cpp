#include "firmware/cli/report.hpp"

#include <algorithm>
#include <cmath>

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
