#include "firmware/record/black_box.hpp"

#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <new>

namespace fw::rec {

BlackBox::BlackBox(const BlackBoxConfig& c)
    : cfg_(c),
      frames_(c.slots),
      eyes_(c.eye_slots),
      enc_(c.level, c.codec),
      hist_(std::make_unique_for_overwrite<uint8_t[]>(c.history_bytes)),
      entries_(std::make_unique<Entry[]>(kMaxEntries)),
      prefix_(std::make_unique_for_overwrite<uint8_t[]>(c.prefix_bytes ? c.prefix_bytes : 1)),
      prefix_entries_(std::make_unique<Entry[]>(c.prefix_frames ? c.prefix_frames : 1)) {}

BlackBox::~BlackBox() { (void)stop(nullptr); }

Status BlackBox::start(const char* dir, const hal::TofDeviceInfo& info, const rt::PipelineParams& params,
                       fw::ErrorText* err) {
  if (thread_.joinable()) return fw::fail(err, Status::Busy, "the black box is already running");
  if (!(cfg_.seconds > 0 && cfg_.seconds <= 600) || cfg_.post_frames > 100'000 || cfg_.max_dumps > 100'000 ||
      cfg_.prefix_frames > 1000)
    return fw::fail(err, Status::InvalidArg, "black box: seconds 0..600, post_frames, prefix_frames 0..1000");
  const uint32_t pixels = uint32_t{info.width} * info.height;
  if (pixels == 0 || pixels > cfg::kMaxFramePixels)
    return fw::fail(err, Status::InvalidArg, "black box: camera mode %ux%u outside 1..%u pixels", info.width,
                    info.height, cfg::kMaxFramePixels);
  const uint32_t one = info.depth_counts ? nativePayloadBytesFor(pixels) : payloadBytesFor(pixels);
  if (cfg_.history_bytes < one)
    return fw::fail(err, Status::InvalidArg, "black box: history_bytes %llu below one raw frame (%u)",
                    (unsigned long long)cfg_.history_bytes, one);
  if (!enc_.ok()) return fw::fail(err, Status::NoSpace, "the compressor could not be initialised");
  struct stat st {};
  if (::stat(dir, &st) != 0 || !S_ISDIR(st.st_mode))
    return fw::fail(err, Status::InvalidArg, "black box: '%s' is not a directory", dir);
  if (std::snprintf(dir_, sizeof dir_, "%s", dir) >= int(sizeof dir_))
    return fw::fail(err, Status::InvalidArg, "black box: directory path too long");
  if (frames_.forEachSlot([&](FrameSlot& s) { return s.frame.reserve(info.width, info.height); }) != Status::Ok ||
      enc_.reserve(pixels) != Status::Ok)
    return fw::fail(err, Status::NoSpace, "black box: no memory for %u frames of %ux%u", frames_.capacity(), info.width,
                    info.height);
  buf_bytes_ = payloadBytesFor(pixels);
  buf_.reset(new (std::nothrow) uint8_t[buf_bytes_]);
  if (!buf_) return fw::fail(err, Status::NoSpace, "black box: no memory for a %u-byte frame buffer", buf_bytes_);
  info_ = info;
  params_ = params;
  stop_.store(false);
  accepting_.store(true, std::memory_order_release);
  thread_ = std::thread([this] { run(); });
  return Status::Ok;
}

void BlackBox::wake() {
  wake_.fetch_add(1, std::memory_order_release);
  wake_.notify_one();
}

Status BlackBox::push(const hal::TofFrameView& f, int64_t t_receive_ns) {
  if (!accepting_.load(std::memory_order_acquire)) return Status::NotReady;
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

Status BlackBox::pushEyes(const rt::EyePositions& e) {
  if (!accepting_.load(std::memory_order_acquire)) return Status::NotReady;
  rt::EyePositions* s = eyes_.tryAcquire();
  if (s == nullptr) return Status::NoSpace;
  *s = e;
  eyes_.commit();
  wake();
  return Status::Ok;
}

bool BlackBox::trigger(MarkReason why, uint32_t seq, int64_t t_capture_ns) {
  if (!accepting_.load(std::memory_order_acquire)) return false;
  if (dumps_.load(std::memory_order_relaxed) + dump_failures_.load(std::memory_order_relaxed) >= cfg_.max_dumps) {
    refused_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  uint32_t idle = kIdle;
  if (!trig_state_.compare_exchange_strong(idle, kClaiming, std::memory_order_acquire)) {
    coalesced_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  pending_ = Mark{why, seq, t_capture_ns, 0, 0};
  trig_state_.store(kReady, std::memory_order_release);
  triggers_.fetch_add(1, std::memory_order_relaxed);
  wake();
  return true;
}

void BlackBox::popOldest() {
  const Entry& e = entries_[(e_head_ + kMaxEntries - e_count_) % kMaxEntries];
  if (e.type == kChunkFrame) hist_frames_.fetch_sub(1, std::memory_order_relaxed);
  --e_count_;
  if (e_count_ == 0) h_pos_ = 0;
}

bool BlackBox::store(const uint8_t* p, uint32_t n, uint32_t type, int64_t t_ns, uint64_t ordinal) {
  const uint64_t cap = cfg_.history_bytes;
  if (n > cap) return false;
  uint64_t pos = h_pos_;
  const bool wrap = pos + n > cap;
  if (wrap) pos = 0;
  // The bytes after the write position belong to the oldest entries: evict them until the new one fits
  // (on a wrap, first the oldest entries between the old position and the end of the buffer).
  while (e_count_ > 0) {
    const Entry& o = entries_[(e_head_ + kMaxEntries - e_count_) % kMaxEntries];
    const bool overlaps = o.off < pos + n && pos < o.off + o.len;
    const bool skipped = wrap && o.off >= h_pos_;
    const bool full = e_count_ == kMaxEntries;
    if (!overlaps && !skipped && !full) break;
    if (o.type == kChunkFrame) evicted_.fetch_add(1, std::memory_order_relaxed);
    popOldest();
  }
  if (e_count_ == 0) pos = 0;
  std::memcpy(hist_.get() + pos, p, n);
  entries_[e_head_] = Entry{pos, n, type, t_ns, ordinal};
  e_head_ = (e_head_ + 1) % kMaxEntries;
  ++e_count_;
  h_pos_ = pos + n;
  if (type == kChunkFrame) hist_frames_.fetch_add(1, std::memory_order_relaxed);
  return true;
}

void BlackBox::evictOld(int64_t keep_from_ns) {
  while (e_count_ > 0) {
    const Entry& o = entries_[(e_head_ + kMaxEntries - e_count_) % kMaxEntries];
    if (o.t_ns >= keep_from_ns) break;
    popOldest();
  }
}

void BlackBox::ingest(FrameSlot& s) {
  const uint32_t n = enc_.encode(viewOf(s.frame, s.planes), s.t_receive_ns, buf_.get(), buf_bytes_);
  if (n == 0) {
    invalid_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  const uint64_t ord = ordinal_++;
  const int64_t t = s.frame.t_capture_ns;
  newest_t_ = t;
  if (prefix_count_ < cfg_.prefix_frames) {
    if (prefix_used_ + n <= cfg_.prefix_bytes) {
      std::memcpy(prefix_.get() + prefix_used_, buf_.get(), n);
      prefix_entries_[prefix_count_++] = Entry{prefix_used_, n, kChunkFrame, t, ord};
      prefix_used_ += n;
      prefix_frames_.store(prefix_count_, std::memory_order_relaxed);
    } else {
      prefix_overflow_.fetch_add(1, std::memory_order_relaxed);
    }
  }
  (void)store(buf_.get(), n, kChunkFrame, t, ord);
  const int64_t window = int64_t(std::llround(double(cfg_.seconds) * 1e9));
  const bool collecting = trig_state_.load(std::memory_order_relaxed) == kCollecting;
  evictOld((collecting ? active_.t_ns : t) - window);
  if (collecting && t > active_.t_ns) ++post_seen_;
}

void BlackBox::ingestEyes() {
  while (rt::EyePositions* e = eyes_.peek()) {
    uint8_t b[kEyesBytes];
    encodeEyes(*e, b);
    const int64_t t = e->t_ns;
    eyes_.release();
    (void)store(b, kEyesBytes, kChunkEyes, t, 0);
  }
}

void BlackBox::dump() {
  const uint32_t index = dumps_.load() + dump_failures_.load();
  char path[224];
  std::snprintf(path, sizeof path, "%s/blackbox-%03u.brec", dir_, index);
  EndTotals t;
  const uint64_t first_hist_frame = [&] {
    for (uint32_t i = 0; i < e_count_; ++i) {
      const Entry& e = entries_[(e_head_ + kMaxEntries - e_count_ + i) % kMaxEntries];
      if (e.type == kChunkFrame) return e.ordinal;
    }
    return ordinal_;
  }();
  Mark m = active_;
  for (uint32_t i = 0; i < e_count_; ++i) {
    const Entry& e = entries_[(e_head_ + kMaxEntries - e_count_ + i) % kMaxEntries];
    if (e.type == kChunkFrame) (e.t_ns <= m.t_ns ? m.pre_frames : m.post_frames) += 1;
  }
  bool ok =
      w_.create(path, kFileFlagBlackBox, &error_) == Status::Ok && w_.writeStart(info_, params_, &error_) == Status::Ok;
  uint8_t mk[kMarkBytes];
  encodeMark(m, mk);
  ok = ok && w_.chunk(kChunkMark, mk, kMarkBytes, &error_) == Status::Ok;
  for (uint32_t i = 0; ok && i < prefix_count_; ++i) {
    const Entry& e = prefix_entries_[i];
    if (e.ordinal >= first_hist_frame) break;
    ok = w_.chunk(kChunkFrame, prefix_.get() + e.off, e.len, &error_) == Status::Ok;
    ++t.frames;
  }
  for (uint32_t i = 0; ok && i < e_count_; ++i) {
    const Entry& e = entries_[(e_head_ + kMaxEntries - e_count_ + i) % kMaxEntries];
    ok = w_.chunk(e.type, hist_.get() + e.off, e.len, &error_) == Status::Ok;
    (e.type == kChunkFrame ? t.frames : t.eyes) += 1;
  }
  t.dropped = uint32_t(dropped_.load(std::memory_order_relaxed));
  t.bytes = w_.bytes() + RecordingWriter::chunkBytes(kEndBytes);
  uint8_t en[kEndBytes];
  encodeEnd(t, en);
  ok = ok && w_.chunk(kChunkEnd, en, kEndBytes, &error_) == Status::Ok;
  ok = (w_.close(&error_) == Status::Ok) && ok;
  (ok ? dumps_ : dump_failures_).fetch_add(1);
}

void BlackBox::activatePending() {
  if (trig_state_.load(std::memory_order_acquire) != kReady) return;
  active_ = pending_;
  post_seen_ = 0;
  // Frames after the trigger frame that are already in memory count toward the post-trigger frames.
  for (uint32_t i = 0; i < e_count_; ++i) {
    const Entry& e = entries_[(e_head_ + kMaxEntries - e_count_ + i) % kMaxEntries];
    if (e.type == kChunkFrame && e.t_ns > active_.t_ns) ++post_seen_;
  }
  trig_state_.store(kCollecting, std::memory_order_relaxed);
}

void BlackBox::run() {
  for (;;) {
    const uint32_t w = wake_.load(std::memory_order_acquire);
    bool any = false;
    ingestEyes();
    activatePending();
    while (FrameSlot* s = frames_.peek()) {
      any = true;
      ingest(*s);
      frames_.release();
      // A trigger that arrived before the next frame was handed over applies to that frame already.
      activatePending();
      if (trig_state_.load(std::memory_order_relaxed) == kCollecting && post_seen_ >= cfg_.post_frames) break;
    }
    activatePending();
    const uint32_t st = trig_state_.load(std::memory_order_acquire);
    const bool stopping = stop_.load(std::memory_order_acquire);
    if (st == kCollecting && (post_seen_ >= cfg_.post_frames || (stopping && frames_.peek() == nullptr))) {
      dump();
      trig_state_.store(kIdle, std::memory_order_release);
      any = true;
    }
    if (!any && stopping && frames_.peek() == nullptr && st != kClaiming && st != kReady) break;
    if (!any) wake_.wait(w, std::memory_order_acquire);
  }
}

Status BlackBox::stop(fw::ErrorText* err) {
  if (!thread_.joinable()) return Status::Ok;
  accepting_.store(false, std::memory_order_release);
  stop_.store(true, std::memory_order_release);
  wake();
  thread_.join();
  if (dump_failures_.load() > 0) {
    if (err) *err = error_;
    return Status::IoError;
  }
  return Status::Ok;
}

BlackBoxCounters BlackBox::counters() const {
  BlackBoxCounters c;
  c.frames_pushed = pushed_.load(std::memory_order_relaxed);
  c.frames_dropped = dropped_.load(std::memory_order_relaxed);
  c.frames_invalid = invalid_.load(std::memory_order_relaxed);
  c.frames_evicted_space = evicted_.load(std::memory_order_relaxed);
  c.history_frames = hist_frames_.load(std::memory_order_relaxed);
  c.prefix_frames = prefix_frames_.load(std::memory_order_relaxed);
  c.prefix_overflow = prefix_overflow_.load(std::memory_order_relaxed);
  c.triggers = triggers_.load(std::memory_order_relaxed);
  c.coalesced = coalesced_.load(std::memory_order_relaxed);
  c.refused = refused_.load(std::memory_order_relaxed);
  c.dumps = dumps_.load(std::memory_order_relaxed);
  c.dump_failures = dump_failures_.load(std::memory_order_relaxed);
  return c;
}

void BlackBox::lastDump(char* out, uint32_t cap) const {
  if (cap == 0) return;
  const uint32_t n = dumps_.load() + dump_failures_.load();
  if (n == 0) {
    out[0] = 0;
    return;
  }
  std::snprintf(out, cap, "%s/blackbox-%03u.brec", dir_, n - 1);
}

}  // namespace fw::rec
