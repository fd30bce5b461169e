#include "drivers/kinect2/iso_assembler.hpp"

#include <cstring>

namespace kinect2 {

namespace {
uint32_t rd32(const uint8_t* p) {
  return p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
}
void wr32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
//! A jump of the sequence larger than this is a restart of the sensor's counter, not lost frames.
constexpr uint32_t kMaxSequenceGap = 1000;
}  // namespace

SubPacketFooter decodeFooter(const uint8_t* p) {
  SubPacketFooter f;
  f.magic0 = rd32(p + 0);
  f.magic1 = rd32(p + 4);
  f.timestamp = rd32(p + 8);
  f.sequence = rd32(p + 12);
  f.subsequence = rd32(p + 16);
  f.length = rd32(p + 20);
  return f;
}

void encodeFooter(const SubPacketFooter& f, uint8_t* out) {
  std::memset(out, 0, kFooterBytes);
  wr32(out + 0, f.magic0);
  wr32(out + 4, f.magic1);
  wr32(out + 8, f.timestamp);
  wr32(out + 12, f.sequence);
  wr32(out + 16, f.subsequence);
  wr32(out + 20, f.length);
}

fw::Status IsoFrameAssembler::reserve() {
  if (work_.reserve(kSubPacketBytes) != fw::Status::Ok || buf_a_.reserve(kFrameBytes) != fw::Status::Ok ||
      buf_b_.reserve(kFrameBytes) != fw::Status::Ok)
    return fw::Status::NoSpace;
  filling_ = &buf_a_;
  ready_ = &buf_b_;
  have_ready_ = false;
  restart();
  return fw::Status::Ok;
}

void IsoFrameAssembler::restart() {
  work_len_ = 0;
  max_packet_ = 0;
  discarding_ = false;
  have_cur_ = false;
  cur_done_ = false;
  cur_mask_ = 0;
}

void IsoFrameAssembler::packetLost() {
  ++c_.lost_packets;
  // The lost bytes belonged to the sub-packet under way, or began the next one: either way nothing up to
  // the next boundary can be whole.
  work_len_ = 0;
  discarding_ = true;
}

bool IsoFrameAssembler::feed(const uint8_t* p, std::size_t len) {
  if (!reserved()) return false;
  ++c_.packets;
  c_.bytes += len;
  if (len == 0) {
    if (work_len_ > 0 && !discarding_) ++c_.short_subpackets;
    work_len_ = 0;
    discarding_ = false;
    return false;
  }
  if (len > max_packet_) max_packet_ = len;
  if (discarding_) {
    // A packet shorter than the stream's full ones ends a sub-packet: the next one starts clean.
    if (len < max_packet_) discarding_ = false;
    return false;
  }
  if (work_len_ + len > kSubPacketBytes) {
    ++c_.overflows;
    work_len_ = 0;
    discarding_ = true;
    return false;
  }
  std::memcpy(work_.data() + work_len_, p, len);
  work_len_ += len;
  if (work_len_ < kSubPacketBytes) {
    if (len < max_packet_) {  // a sub-packet's last packet, yet the bytes fall short: drop them
      ++c_.short_subpackets;
      work_len_ = 0;
    }
    return false;
  }
  work_len_ = 0;
  return subPacketDone();
}

bool IsoFrameAssembler::subPacketDone() {
  const SubPacketFooter f = decodeFooter(work_.data() + kImageBytes);
  if (f.length != kImageBytes || f.subsequence >= kImagesPerFrame) {
    ++c_.bad_footer;
    return false;
  }
  ++c_.subpackets;
  if (!have_cur_ || f.sequence != cur_seq_) {
    if (have_cur_) {
      if (!cur_done_) ++c_.incomplete;
      const uint32_t gap = f.sequence - cur_seq_ - 1u;  // wraps to large for an older sequence
      if (gap > 0 && gap < kMaxSequenceGap) c_.lost += gap;
    }
    have_cur_ = true;
    cur_seq_ = f.sequence;
    cur_mask_ = 0;
    cur_done_ = false;
  }
  const uint32_t bit = 1u << f.subsequence;
  if (cur_done_ || (cur_mask_ & bit)) {
    ++c_.duplicates;
    return false;
  }
  std::memcpy(filling_->data() + std::size_t{f.subsequence} * kImageBytes, work_.data(), kImageBytes);
  cur_mask_ |= bit;
  if (cur_mask_ != kAllImagesMask) return false;
  fw::ReservedArray<uint8_t>* t = ready_;
  ready_ = filling_;
  filling_ = t;
  have_ready_ = true;
  ready_seq_ = f.sequence;
  ready_ts_ = f.timestamp;
  cur_done_ = true;
  ++c_.frames;
  return true;
}

}  // namespace kinect2
