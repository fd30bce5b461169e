#include "drivers/usb_tof/tof_protocol.hpp"

#include <zlib.h>

#include <bit>
#include <cmath>
#include <cstring>

namespace drv::usbtof {

static_assert(std::endian::native == std::endian::little,
              "plane payloads are copied straight into the frame arrays: a big-endian host needs byte swaps here");

namespace {

void put16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
}
void put32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
void put64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
void putF32(uint8_t* p, float f) { put32(p, std::bit_cast<uint32_t>(f)); }
uint16_t get16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t get32(const uint8_t* p) {
  return uint32_t{p[0]} | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
}
uint64_t get64(const uint8_t* p) { return uint64_t{get32(p)} | (uint64_t{get32(p + 4)} << 32); }
float getF32(const uint8_t* p) { return std::bit_cast<float>(get32(p)); }

// Header field offsets (PROTOCOL.md, "Frame header").
constexpr uint32_t kOffMagic = 0, kOffVersion = 4, kOffHeaderSize = 6, kOffSeq = 8, kOffFlags = 12, kOffTs = 16,
                   kOffWidth = 24, kOffHeight = 26, kOffPlanes = 28, kOffPayloadLen = 32, kOffPayloadCrc = 36,
                   kOffHeaderCrc = 60;
// Info block offsets (PROTOCOL.md, "Device info").
constexpr uint32_t kIOffMagic = 0, kIOffVersion = 4, kIOffWidth = 6, kIOffHeight = 8, kIOffPlanes = 10,
                   kIOffSerial = 12, kIOffFirmware = 32, kIOffFx = 44, kIOffFy = 48, kIOffCx = 52, kIOffCy = 56,
                   kIOffCrc = 60;
static_assert(kIOffSerial + kSerialBytes == kIOffFirmware && kIOffFirmware + kFirmwareBytes == kIOffFx);

void copyAscii(char* dst, size_t dst_cap, const uint8_t* src, size_t n) {
  size_t i = 0;
  for (; i < n && i + 1 < dst_cap && src[i] != 0; ++i) {
    const uint8_t c = src[i];
    dst[i] = (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  for (; i < dst_cap; ++i) dst[i] = 0;
}

}  // namespace

uint32_t crc32Update(uint32_t crc, const uint8_t* data, size_t n) {
  // zlib takes uInt lengths: feed in bounded pieces.
  while (n > 0) {
    const uInt piece = n > (1u << 30) ? (1u << 30) : static_cast<uInt>(n);
    crc = static_cast<uint32_t>(::crc32(crc, data, piece));
    data += piece;
    n -= piece;
  }
  return crc;
}

uint32_t payloadBytes(uint32_t planes, uint16_t width, uint16_t height) {
  const uint64_t px = uint64_t{width} * height;
  uint64_t total = 0;
  for (uint32_t i = 0; i < kPlaneCount; ++i)
    if (planes & (1u << i)) total += px * kPlaneSampleBytes[i];
  return total > 0xffffffffu ? 0xffffffffu : static_cast<uint32_t>(total);
}

void encodeHeader(const FrameHeader& h, uint8_t out[kHeaderSize]) {
  std::memset(out, 0, kHeaderSize);
  put32(out + kOffMagic, h.magic);
  put16(out + kOffVersion, h.version);
  put16(out + kOffHeaderSize, h.header_size);
  put32(out + kOffSeq, h.sequence);
  put32(out + kOffFlags, h.flags);
  put64(out + kOffTs, h.timestamp_us);
  put16(out + kOffWidth, h.width);
  put16(out + kOffHeight, h.height);
  put32(out + kOffPlanes, h.planes);
  put32(out + kOffPayloadLen, h.payload_length);
  put32(out + kOffPayloadCrc, h.payload_crc);
  put32(out + kOffHeaderCrc, crc32Update(0, out, kOffHeaderCrc));
}

fw::Status decodeHeader(const uint8_t in[kHeaderSize], FrameHeader& h) {
  h.magic = get32(in + kOffMagic);
  h.version = get16(in + kOffVersion);
  h.header_size = get16(in + kOffHeaderSize);
  h.sequence = get32(in + kOffSeq);
  h.flags = get32(in + kOffFlags);
  h.timestamp_us = get64(in + kOffTs);
  h.width = get16(in + kOffWidth);
  h.height = get16(in + kOffHeight);
  h.planes = get32(in + kOffPlanes);
  h.payload_length = get32(in + kOffPayloadLen);
  h.payload_crc = get32(in + kOffPayloadCrc);
  h.header_crc = get32(in + kOffHeaderCrc);
  return crc32Update(0, in, kOffHeaderCrc) == h.header_crc ? fw::Status::Ok : fw::Status::BadData;
}

fw::Status validateHeader(const FrameHeader& h, uint16_t expect_width, uint16_t expect_height) {
  if (h.magic != kFrameMagic || h.version != kFrameVersion || h.header_size != kHeaderSize) return fw::Status::BadData;
  if (h.width != expect_width || h.height != expect_height) return fw::Status::BadData;
  if (uint32_t{h.width} * h.height > cfg::kMaxFramePixels || h.width == 0 || h.height == 0) return fw::Status::BadData;
  if ((h.planes & ~kPlanesAll) != 0 || (h.planes & kPlanesRequired) != kPlanesRequired) return fw::Status::BadData;
  if (h.payload_length != payloadBytes(h.planes, h.width, h.height) || h.payload_length > kMaxPayloadBytes)
    return fw::Status::BadData;
  return fw::Status::Ok;
}

void encodeInfo(const hal::TofDeviceInfo& info, uint8_t out[kInfoSize]) {
  std::memset(out, 0, kInfoSize);
  put32(out + kIOffMagic, kInfoMagic);
  put16(out + kIOffVersion, kInfoVersion);
  put16(out + kIOffWidth, info.width);
  put16(out + kIOffHeight, info.height);
  put16(out + kIOffPlanes, static_cast<uint16_t>(kPlanesAll));
  for (uint32_t i = 0; i < kSerialBytes && i < sizeof(info.serial) && info.serial[i]; ++i)
    out[kIOffSerial + i] = static_cast<uint8_t>(info.serial[i]);
  for (uint32_t i = 0; i < kFirmwareBytes && i < sizeof(info.firmware) && info.firmware[i]; ++i)
    out[kIOffFirmware + i] = static_cast<uint8_t>(info.firmware[i]);
  putF32(out + kIOffFx, info.intrinsics.fx);
  putF32(out + kIOffFy, info.intrinsics.fy);
  putF32(out + kIOffCx, info.intrinsics.cx);
  putF32(out + kIOffCy, info.intrinsics.cy);
  put32(out + kIOffCrc, crc32Update(0, out, kIOffCrc));
}

fw::Status decodeInfo(const uint8_t* in, uint32_t len, hal::TofDeviceInfo& info) {
  if (len != kInfoSize) return fw::Status::BadData;
  if (get32(in + kIOffMagic) != kInfoMagic || get16(in + kIOffVersion) != kInfoVersion) return fw::Status::BadData;
  if (crc32Update(0, in, kIOffCrc) != get32(in + kIOffCrc)) return fw::Status::BadData;
  hal::TofDeviceInfo d;
  d.width = get16(in + kIOffWidth);
  d.height = get16(in + kIOffHeight);
  if (d.width == 0 || d.height == 0 || uint32_t{d.width} * d.height > cfg::kMaxFramePixels) return fw::Status::BadData;
  if ((get16(in + kIOffPlanes) & kPlanesRequired) != kPlanesRequired) return fw::Status::BadData;
  copyAscii(d.serial, sizeof(d.serial), in + kIOffSerial, kSerialBytes);
  copyAscii(d.firmware, sizeof(d.firmware), in + kIOffFirmware, kFirmwareBytes);
  d.intrinsics.fx = getF32(in + kIOffFx);
  d.intrinsics.fy = getF32(in + kIOffFy);
  d.intrinsics.cx = getF32(in + kIOffCx);
  d.intrinsics.cy = getF32(in + kIOffCy);
  const float k[4] = {d.intrinsics.fx, d.intrinsics.fy, d.intrinsics.cx, d.intrinsics.cy};
  for (float v : k)
    if (!std::isfinite(v)) return fw::Status::BadData;
  if (!(d.intrinsics.fx > 0) || !(d.intrinsics.fy > 0)) return fw::Status::BadData;
  info = d;
  return fw::Status::Ok;
}

uint32_t encodePayload(const hal::TofFrame& frame, uint32_t planes, uint8_t* out, uint32_t cap) {
  const uint32_t n = uint32_t{frame.width} * frame.height;
  if (n > frame.capacity()) return 0;
  const uint32_t need = payloadBytes(planes, frame.width, frame.height);
  if (need > cap) return 0;
  const void* src[kPlaneCount] = {frame.amplitude.data(), frame.distance_m.data(), frame.x.data(),
                                  frame.y.data(),         frame.z.data(),          frame.grey.data()};
  uint32_t off = 0;
  for (uint32_t i = 0; i < kPlaneCount; ++i) {
    if (!(planes & (1u << i))) continue;
    std::memcpy(out + off, src[i], size_t{n} * kPlaneSampleBytes[i]);
    off += n * kPlaneSampleBytes[i];
  }
  return off;
}

uint32_t frameContentCrc(const hal::TofFrame& f) {
  const size_t n = size_t{f.width} * f.height;
  if (n > f.capacity()) return 0;
  uint32_t c = 0;
  c = crc32Update(c, reinterpret_cast<const uint8_t*>(f.amplitude.data()), n * 2);
  c = crc32Update(c, reinterpret_cast<const uint8_t*>(f.distance_m.data()), n * 4);
  c = crc32Update(c, reinterpret_cast<const uint8_t*>(f.x.data()), n * 4);
  c = crc32Update(c, reinterpret_cast<const uint8_t*>(f.y.data()), n * 4);
  c = crc32Update(c, reinterpret_cast<const uint8_t*>(f.z.data()), n * 4);
  c = crc32Update(c, reinterpret_cast<const uint8_t*>(f.grey.data()), n * 2);
  return c;
}

}  // namespace drv::usbtof
