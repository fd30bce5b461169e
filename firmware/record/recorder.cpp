#include "firmware/record/recorder.hpp"

#include <cstdio>
#include <new>

namespace fw::rec {

Recorder::Recorder(const RecorderConfig& c) : cfg_(c), frames_(c.slots), eyes_(c.eye_slots), enc_(c.level, c.codec) {}

Recorder::~Recorder() { (void)stop(nullptr); }

Status Recorder::start(const char* path, const hal::TofDeviceInfo& info, const rt::PipelineParams& params,
                       fw::ErrorText* err) {
  if (thread_.joinable()) return fw::fail(err, Status::Busy, "%s: the recorder is already running", path);
  const uint32_t pixels = uint32_t{info.width} * info.height;
  if (pixels == 0 || pixels > cfg::kMaxFramePixels)
    return fw::fail(err, Status::InvalidArg, "recording: camera mode %ux%u outside 1..%u pixels", info.width,
                    info.height, cfg::kMaxFramePixels);
  if (cfg_.max_bytes < minRecordingBytes(pixels))
    return fw::fail(err, Status::InvalidArg, "recording cap %llu bytes is below the minimum %llu",
                    (unsigned long long)cfg_.max_bytes, (unsigned long long)minRecordingBytes(pixels));
  if (cfg_.on_cap == CapPolicy::Rotate && (cfg_.max_files < 1 || cfg_.max_files > 1000))
    return fw::fail(err, Status::InvalidArg, "max_files %u outside 1..1000", cfg_.max_files);
  if (!enc_.ok()) return fw::fail(err, Status::NoSpace, "the compressor could not be initialised");
  if (std::snprintf(path_, sizeof path_, "%s", path) >= int(sizeof path_))
    return fw::fail(err, Status::InvalidArg, "recording path longer than %zu bytes", sizeof path_ - 8);
  if (frames_.forEachSlot([&](FrameSlot& s) { return s.frame.reserve(info.width, info.height); }) != Status::Ok ||
      enc_.reserve(pixels) != Status::Ok)
    return fw::fail(err, Status::NoSpace, "recording: no memory for %u frames of %ux%u", frames_.capacity(), info.width,
                    info.height);
  buf_bytes_ = payloadBytesFor(pixels);
  buf_.reset(new (std::nothrow) uint8_t[buf_bytes_]);
  if (!buf_) return fw::fail(err, Status::NoSpace, "recording: no memory for a %u-byte frame buffer", buf_bytes_);
  info_ = info;
  params_ = params;
  error_ = {};
  if (!openFile(0)) {
    if (err) *err = error_;
    return Status::IoError;
  }
  stop_.store(false);
  accepting_.store(true, std::memory_order_release);
  thread_ = std::thread([this] { run(); });
  return Status::Ok;
}

void Recorder::wake() {
  wake_.fetch_add(1, std::memory_order_release);
  wake_.notify_one();
}

Status Recorder::push(const hal::TofFrameView& f, int64_t t_receive_ns) {
  if (!accepting_.load(std::memory_order_acquire)) {
    refused_.fetch_add(1, std::memory_order_relaxed);
    return Status::NotReady;
  }
  FrameSlot* s = frames_.tryAcquire();
  if (s == nullptr) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return Status::NoSpace;
  }
  if (!copyFrame(f, t_receive_ns, *s)) {
    invalid_.fetch_add(1, std::memory_order_relaxed);
    return Status::InvalidArg;
  }
  frames_.commit();
  pushed_.fetch_add(1, std::memory_order_relaxed);
  wake();
  return Status::Ok;
}

Status Recorder::pushEyes(const rt::EyePositions& e) {
  if (!accepting_.load(std::memory_order_acquire)) return Status::NotReady;
  rt::EyePositions* s = eyes_.tryAcquire();
  if (s == nullptr) {
    eyes_dropped_.fetch_add(1, std::memory_order_relaxed);
    return Status::NoSpace;
  }
  *s = e;
  eyes_.commit();
  wake();
  return Status::Ok;
}

bool Recorder::openFile(uint32_t index) {
  char name[192];
  if (index == 0) std::snprintf(name, sizeof name, "%s", path_);
  else std::snprintf(name, sizeof name, "%s.%u", path_, index);
  file_ = {};
  file_.file_index = index;
  file_.dropped = uint32_t(dropped_.load(std::memory_order_relaxed));  // baseline; the end chunk stores the delta
  if (w_.create(name, 0, &error_) != Status::Ok || w_.writeStart(info_, params_, &error_) != Status::Ok) {
    write_errors_.fetch_add(1);
    (void)w_.close();
    return false;
  }
  files_.fetch_add(1);
  return true;
}

bool Recorder::finishFile(StopReason why) {
  if (!w_.isOpen()) return true;
  EndTotals t = file_;
  t.dropped = uint32_t(dropped_.load(std::memory_order_relaxed)) - file_.dropped;
  t.stop = why;
  t.refused = uint32_t(refused_.load(std::memory_order_relaxed));
  t.bytes = w_.bytes() + RecordingWriter::chunkBytes(kEndBytes);
  uint8_t e[kEndBytes];
  encodeEnd(t, e);
  bool ok = w_.chunk(kChunkEnd, e, kEndBytes, &error_) == Status::Ok;
  ok = (w_.close(&error_) == Status::Ok) && ok;
  bytes_closed_ += t.bytes;
  bytes_total_.store(bytes_closed_, std::memory_order_relaxed);
  if (!ok) write_errors_.fetch_add(1);
  return ok;
}

bool Recorder::writeFrame(FrameSlot& s) {
  const uint32_t n = enc_.encode(viewOf(s.frame, s.planes), s.t_receive_ns, buf_.get(), buf_bytes_);
  if (n == 0) {  // copyFrame() already checked the view; nothing else makes encode() fail
    invalid_.fetch_add(1, std::memory_order_relaxed);
    return true;
  }
  // Always leave room for the end chunk.
  const uint64_t need = RecordingWriter::chunkBytes(n) + RecordingWriter::chunkBytes(kEndBytes);
  if (w_.bytes() + need > cfg_.max_bytes) {
    const bool rotate = cfg_.on_cap == CapPolicy::Rotate && file_.file_index + 1 < cfg_.max_files;
    if (!finishFile(StopReason::SizeCap)) return false;
    if (!rotate) {
      capped_.store(true);
      return false;
    }
    rotations_.fetch_add(1);
    if (!openFile(file_.file_index + 1)) return false;
  }
  if (w_.chunk(kChunkFrame, buf_.get(), n, &error_) != Status::Ok) {
    write_errors_.fetch_add(1);
    return false;
  }
  ++file_.frames;
  written_.fetch_add(1, std::memory_order_relaxed);
  raw_total_.fetch_add(planeBytes(s.planes, uint32_t{s.frame.width} * s.frame.height), std::memory_order_relaxed);
  bytes_total_.store(bytes_closed_ + w_.bytes(), std::memory_order_relaxed);
  return true;
}

bool Recorder::writeEyes() {
  while (rt::EyePositions* e = eyes_.peek()) {
    uint8_t b[kEyesBytes];
    encodeEyes(*e, b);
    eyes_.release();
    if (w_.bytes() + RecordingWriter::chunkBytes(kEyesBytes) + RecordingWriter::chunkBytes(kEndBytes) > cfg_.max_bytes)
      continue;  // the next frame decides whether to rotate or stop; an observation is not worth a rotation
    if (w_.chunk(kChunkEyes, b, kEyesBytes, &error_) != Status::Ok) {
      write_errors_.fetch_add(1);
      return false;
    }
    ++file_.eyes;
    eyes_written_.fetch_add(1, std::memory_order_relaxed);
  }
  return true;
}

void Recorder::run() {
  bool ok = true;
  for (;;) {
    const uint32_t w = wake_.load(std::memory_order_acquire);
    bool any = false;
    if (ok) ok = writeEyes();
    while (FrameSlot* s = frames_.peek()) {
      any = true;
      if (ok) ok = writeFrame(*s);
      if (!ok) refused_.fetch_add(1, std::memory_order_relaxed);
      frames_.release();
      if (!ok) accepting_.store(false, std::memory_order_release);
    }
    if (!any && stop_.load(std::memory_order_acquire)) break;
    if (!any) wake_.wait(w, std::memory_order_acquire);
  }
  if (ok) (void)writeEyes();
  if (w_.isOpen()) (void)finishFile(StopReason::Closed);
}

Status Recorder::stop(fw::ErrorText* err) {
  if (!thread_.joinable()) return Status::Ok;
  accepting_.store(false, std::memory_order_release);
  stop_.store(true, std::memory_order_release);
  wake();
  thread_.join();
  if (write_errors_.load() > 0) {
    if (err) *err = error_;
    return Status::IoError;
  }
  return Status::Ok;
}

RecorderCounters Recorder::counters() const {
  RecorderCounters c;
  c.frames_pushed = pushed_.load(std::memory_order_relaxed);
  c.frames_dropped = dropped_.load(std::memory_order_relaxed);
  c.frames_invalid = invalid_.load(std::memory_order_relaxed);
  c.frames_written = written_.load(std::memory_order_relaxed);
  c.frames_refused = refused_.load(std::memory_order_relaxed);
  c.eyes_written = eyes_written_.load(std::memory_order_relaxed);
  c.eyes_dropped = eyes_dropped_.load(std::memory_order_relaxed);
  c.bytes_written = bytes_total_.load(std::memory_order_relaxed);
  c.raw_bytes = raw_total_.load(std::memory_order_relaxed);
  c.files = files_.load(std::memory_order_relaxed);
  c.rotations = rotations_.load(std::memory_order_relaxed);
  c.write_errors = write_errors_.load(std::memory_order_relaxed);
  c.capped = capped_.load(std::memory_order_relaxed);
  return c;
}

}  // namespace fw::rec
