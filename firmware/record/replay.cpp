#include "firmware/record/replay.hpp"

#include <cstring>

namespace fw::rec {

void ResultHash::bytes(const void* p, uint32_t n) {
  const uint8_t* b = static_cast<const uint8_t*>(p);
  for (uint32_t i = 0; i < n; ++i) {
    h_ ^= b[i];
    h_ *= 0x100000001b3ull;
  }
}

void ResultHash::f(float v) {
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  u(bits);
}

void ResultHash::box(const rt::HandBox& b) {
  auto v3 = [&](const hal::Vec3& p) { f(p.x), f(p.y), f(p.z); };
  v3(b.centre);
  for (const auto& a : b.axes) v3(a);
  for (float e : b.extents) f(e);
  for (float e : b.eigenvalues) f(e);
  for (const auto& c : b.sphere_centres) v3(c);
  f(b.sphere_radius);
  u(b.points);
}

void ResultHash::add(const rt::FrameResult& r) {
  u(r.seq);
  bytes(&r.t_capture_ns, 8);
  const rt::StageCounts& c = r.counts;
  for (uint32_t v : {c.input_pixels, c.valid, c.amplitude, c.background, c.cloud, c.downsample_stride, c.inliers,
                     c.clusters, c.small_clusters, c.selected})
    u(v);
  u(uint32_t(r.detected) | uint32_t(r.reason) << 8 | uint32_t(r.state) << 16 | uint32_t(r.hand) << 24);
  u(uint32_t(r.cluster_index));
  u(uint32_t(r.gated));
  box(r.raw);
  box(r.box);
  box(r.box_display);
  ++n_;
}

Replayer::Replayer() = default;
Replayer::~Replayer() = default;

Status Replayer::open(const char* path, io::IoError* err) {
  hash_ = {};
  FW_TRY(reader_.open(path, err));
  const char* why = nullptr;
  if (rt::validate(reader_.params(), &why) != Status::Ok)
    return io::ioFail(err, Status::BadData, "%s: recorded configuration is invalid: %s", path, why);
  pipeline_ = std::make_unique<rt::Pipeline>(reader_.params(), clock_);
  if (pipeline_->reserveFor(reader_.info().width, reader_.info().height) != Status::Ok)
    return io::ioFail(err, Status::NoSpace, "%s: no memory for the pipeline at %ux%u", path, reader_.info().width,
                      reader_.info().height);
  return Status::Ok;
}

Status Replayer::enablePhysics(const rt::phys::PhysicsConfig& c, const char** why) {
  physics_ = std::make_unique<rt::phys::PhysicsStage>();
  return physics_->init(c, why);
}

Status Replayer::step(ReadItem& item, rt::FrameResult& r, bool& is_frame, io::IoError* err) {
  is_frame = false;
  if (!pipeline_) return io::ioFail(err, Status::NotReady, "no recording open");
  FW_TRY(reader_.next(item, err));
  if (item.type != kChunkFrame) return Status::Ok;
  r = {};
  if (pipeline_->processFrame(reader_.view(), r) != Status::Ok)
    return io::ioFail(err, Status::BadData, "chunk %u at byte %llu: the pipeline rejected frame %u", item.index,
                      (unsigned long long)item.offset, reader_.meta().seq);
  if (physics_ && physics_->step(r) != Status::Ok)
    return io::ioFail(err, Status::NoSpace, "frame %u: the physics stage failed (arena exhausted; the scene was reset)",
                      reader_.meta().seq);
  hash_.add(r);
  is_frame = true;
  return Status::Ok;
}

}  // namespace fw::rec
