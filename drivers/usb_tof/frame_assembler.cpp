#include "drivers/usb_tof/frame_assembler.hpp"

#include <cstring>

namespace drv::usbtof {

namespace {
constexpr uint8_t kMagicBytes[4] = {static_cast<uint8_t>(kFrameMagic), static_cast<uint8_t>(kFrameMagic >> 8),
                                    static_cast<uint8_t>(kFrameMagic >> 16), static_cast<uint8_t>(kFrameMagic >> 24)};
// Matching restarts cleanly after a mismatch only because no magic byte repeats.
static_assert(kMagicBytes[0] != kMagicBytes[1] && kMagicBytes[0] != kMagicBytes[2] && kMagicBytes[0] != kMagicBytes[3]);
// A re-hunt of a bad header's bytes cannot contain another whole header, so recursion stops at depth 1.
constexpr int kMaxDepth = 2;
}  // namespace

void FrameAssembler::reset() {
  state_ = State::Hunting;
  magic_matched_ = 0;
  skipped_ = false;
  header_fill_ = 0;
  have_seq_ = false;
  dropped_since_good_ = 0;
}

void FrameAssembler::feed(const uint8_t* data, size_t n, bool short_packet) {
  if (n > 0 && data != nullptr) consume(data, n, 0);
  if (!short_packet) return;
  if (state_ != State::Hunting) {
    Counters::inc(counters_.partial_frames);
    Counters::inc(counters_.drops);
    ++dropped_since_good_;
    state_ = State::Hunting;
  } else if (magic_matched_ > 0) {
    Counters::inc(counters_.garbage_bytes, magic_matched_);
    skipped_ = true;
  }
  magic_matched_ = 0;
  header_fill_ = 0;
}

size_t FrameAssembler::consume(const uint8_t* data, size_t n, int depth) {
  size_t i = 0;
  while (i < n) {
    switch (state_) {
      case State::Hunting: {
        const uint8_t b = data[i++];
        if (b == kMagicBytes[magic_matched_]) {
          if (++magic_matched_ == 4) {
            if (skipped_) Counters::inc(counters_.resyncs);
            skipped_ = false;
            std::memcpy(header_, kMagicBytes, 4);
            header_fill_ = 4;
            magic_matched_ = 0;
            state_ = State::Header;
          }
        } else {
          // The bytes of a failed partial match and this byte are garbage, unless this byte starts a new match.
          uint64_t skipped = magic_matched_;
          if (b == kMagicBytes[0]) {
            magic_matched_ = 1;
          } else {
            magic_matched_ = 0;
            ++skipped;
          }
          if (skipped > 0) {
            Counters::inc(counters_.garbage_bytes, skipped);
            skipped_ = true;
          }
        }
        break;
      }
      case State::Header: {
        const size_t take = (kHeaderSize - header_fill_) < (n - i) ? (kHeaderSize - header_fill_) : (n - i);
        std::memcpy(header_ + header_fill_, data + i, take);
        header_fill_ += static_cast<uint32_t>(take);
        i += take;
        if (header_fill_ == kHeaderSize) headerDone(depth);
        break;
      }
      case State::Payload: {
        PlaneDest& p = plan_[plan_index_];
        const size_t take = (p.bytes - plane_fill_) < (n - i) ? (p.bytes - plane_fill_) : (n - i);
        std::memcpy(p.dst + plane_fill_, data + i, take);
        crc_ = crc32Update(crc_, data + i, take);
        plane_fill_ += static_cast<uint32_t>(take);
        payload_fill_ += static_cast<uint32_t>(take);
        i += take;
        if (plane_fill_ == p.bytes) {
          ++plan_index_;
          plane_fill_ = 0;
        }
        if (payload_fill_ == hdr_.payload_length) payloadDone();
        break;
      }
    }
  }
  return i;
}

void FrameAssembler::headerDone(int depth) {
  header_fill_ = 0;
  fw::Status s = decodeHeader(header_, hdr_);
  if (s != fw::Status::Ok) {
    Counters::inc(counters_.crc_errors);
  } else {
    s = validateHeader(hdr_, width_, height_);
    if (s != fw::Status::Ok) Counters::inc(counters_.bad_headers);
  }
  if (s != fw::Status::Ok) {
    Counters::inc(counters_.drops);
    ++dropped_since_good_;
    state_ = State::Hunting;
    magic_matched_ = 0;
    skipped_ = true;
    // The magic may have been a chance match inside garbage: hunt again from the header's second byte.
    uint8_t copy[kHeaderSize - 1];
    std::memcpy(copy, header_ + 1, sizeof copy);
    if (depth < kMaxDepth) {
      consume(copy, sizeof copy, depth + 1);
    } else {
      Counters::inc(counters_.garbage_bytes, sizeof copy);
    }
    return;
  }
  // Plan the payload straight into the sink's buffer; planes the device did not send are zeroed.
  hal::TofFrame& f = sink_.frameBuffer();
  if (uint32_t{hdr_.width} * hdr_.height > f.capacity()) {  // the streamer refuses such a device: defensive
    Counters::inc(counters_.bad_headers);
    Counters::inc(counters_.drops);
    ++dropped_since_good_;
    state_ = State::Hunting;
    magic_matched_ = 0;
    skipped_ = true;
    return;
  }
  f.width = hdr_.width;
  f.height = hdr_.height;
  const uint32_t px = uint32_t{hdr_.width} * hdr_.height;
  uint8_t* dst[kPlaneCount] = {
      reinterpret_cast<uint8_t*>(f.amplitude.data()), reinterpret_cast<uint8_t*>(f.distance_m.data()),
      reinterpret_cast<uint8_t*>(f.x.data()),         reinterpret_cast<uint8_t*>(f.y.data()),
      reinterpret_cast<uint8_t*>(f.z.data()),         reinterpret_cast<uint8_t*>(f.grey.data())};
  plan_count_ = 0;
  for (uint32_t b = 0; b < kPlaneCount; ++b) {
    const uint32_t bytes = px * kPlaneSampleBytes[b];
    if (hdr_.planes & (1u << b)) {
      plan_[plan_count_++] = PlaneDest{dst[b], bytes};
    } else {
      std::memset(dst[b], 0, bytes);
    }
  }
  plan_index_ = 0;
  plane_fill_ = 0;
  payload_fill_ = 0;
  crc_ = 0;
  state_ = State::Payload;
}

void FrameAssembler::payloadDone() {
  state_ = State::Hunting;
  magic_matched_ = 0;
  skipped_ = false;
  if (crc_ != hdr_.payload_crc) {
    Counters::inc(counters_.crc_errors);
    Counters::inc(counters_.drops);
    ++dropped_since_good_;
    return;
  }
  if (have_seq_) {
    const int32_t d = static_cast<int32_t>(hdr_.sequence - last_seq_);
    if (d <= 0) {
      Counters::inc(counters_.seq_stale);
      Counters::inc(counters_.drops);
      return;
    }
    // Frames missing from the sequence that this assembler did not already drop itself were lost
    // upstream (in the device or on the bus): those make a gap.
    const uint64_t missing = static_cast<uint64_t>(d - 1);
    if (missing > dropped_since_good_) {
      Counters::inc(counters_.seq_gaps);
      Counters::inc(counters_.drops, missing - dropped_since_good_);
    }
  }
  dropped_since_good_ = 0;
  have_seq_ = true;
  last_seq_ = hdr_.sequence;
  hal::TofFrame& f = sink_.frameBuffer();
  f.seq = hdr_.sequence;
  Counters::inc(counters_.frames);
  sink_.frameComplete(hdr_);
}

}  // namespace drv::usbtof
