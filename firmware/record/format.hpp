// The recording file format (FORMAT.md): constants, chunk types and the little-endian field helpers that
// the writer, the reader and the black box share. A recording is a 32-byte file header followed by chunks;
// each chunk is a 24-byte header (sync word, type, index, payload length, payload CRC-32, header CRC-32)
// and its payload. Every multi-byte field is little-endian, written and read byte by byte.
#pragma once

#include <cstdint>
#include <cstring>

#include "firmware/config/capacities.hpp"

namespace fw::rec {

inline constexpr uint8_t kFileMagic[8] = {'B', 'R', 'R', 'E', 'C', '\r', '\n', 0x1a};
inline constexpr uint16_t kVersionMajor = 1;  //!< a reader refuses another major version
inline constexpr uint16_t kVersionMinor =
    2;  //!< added chunk types / trailing fields; readers skip what they do not know
//! First minor version whose files carry a BILD chunk (index 2) after CONF.
inline constexpr uint16_t kMinorWithBuild = 1;
//! First minor version whose frames may carry the camera's native planes (Z16 depth, 8-bit amplitude).
inline constexpr uint16_t kMinorWithNative = 2;
inline constexpr uint32_t kFileHeaderBytes = 32;
inline constexpr uint32_t kFileFlagBlackBox = 1u << 0;  //!< written by the black box around a trigger

inline constexpr uint32_t kChunkSync = 0x4b435242u;  //!< "BRCK" in file byte order
inline constexpr uint32_t kChunkHeaderBytes = 24;

constexpr uint32_t fourcc(char a, char b, char c, char d) {
  return uint32_t(uint8_t(a)) | uint32_t(uint8_t(b)) << 8 | uint32_t(uint8_t(c)) << 16 | uint32_t(uint8_t(d)) << 24;
}
enum ChunkType : uint32_t {
  kChunkInfo = fourcc('I', 'N', 'F', 'O'),    //!< device info and intrinsics (first chunk, required)
  kChunkConfig = fourcc('C', 'O', 'N', 'F'),  //!< pipeline parameters as key=value text (second chunk, required)
  kChunkBuild = fourcc('B', 'I', 'L', 'D'),   //!< the writing build's identity (third chunk, from version 1.1)
  kChunkFrame = fourcc('F', 'R', 'A', 'M'),   //!< one ToF frame
  kChunkEyes = fourcc('E', 'Y', 'E', 'S'),    //!< one face-tracker observation (optional)
  kChunkMark = fourcc('M', 'A', 'R', 'K'),    //!< a black-box trigger (optional)
  kChunkEnd = fourcc('E', 'N', 'D', 'S'),     //!< totals; the last chunk of a recording that was closed cleanly
};

inline constexpr uint32_t kInfoBytes = 68;
inline constexpr uint16_t kConfigVersion = 1;
inline constexpr uint32_t kConfigMaxBytes = 8192;
inline constexpr uint32_t kBuildBytes = 104;
inline constexpr uint32_t kFrameHeaderBytes = 56;
inline constexpr uint32_t kEyesBytes = 36;
inline constexpr uint32_t kMarkBytes = 24;
inline constexpr uint32_t kEndBytes = 40;

// Frame planes, in the order they are stored; bit i of the plane mask says plane i is present.
// A frame holds either x, y, z (float planes, the camera's own or derived) or the native depth counts (Z16,
// from version 1.2) from which the reader makes x, y, z and distance through fw::backProjectImage, as the
// driver did. The amplitude is stored as u16 (plane 0) or, when every value came as one byte, u8 (plane 7).
enum Plane : uint8_t {
  kPlaneAmplitude = 0,
  kPlaneDistance,
  kPlaneX,
  kPlaneY,
  kPlaneZ,
  kPlaneGrey,
  kPlaneDepth,
  kPlaneAmplitude8,
  kPlaneCount
};
inline constexpr uint8_t kPlaneBytes[kPlaneCount] = {2, 4, 4, 4, 4, 2, 2, 1};
inline constexpr uint8_t kPlanesRequired = (1u << kPlaneX) | (1u << kPlaneY) | (1u << kPlaneZ);
//! Planes a native (Z16) frame derives instead of storing.
inline constexpr uint8_t kPlanesDerived = kPlanesRequired | (1u << kPlaneDistance);
inline constexpr uint8_t kPlanesAll = 0xff;
//! Bytes of the largest plane set of a frame of `pixels` pixels (the float planes with amplitude and grey).
constexpr uint32_t rawFrameBytes(uint32_t pixels) { return pixels * (2 + 4 + 4 + 4 + 4 + 2); }
//! Bytes a Z16 camera's frame of `pixels` pixels needs at most: depth counts and a 16-bit infrared (such a
//! camera has no grey plane; a native frame that had one would be 6 bytes a pixel, and the black box would
//! make room for it by evicting older frames).
constexpr uint32_t nativeFrameBytes(uint32_t pixels) { return pixels * (2 + 2); }

enum Codec : uint8_t {
  kCodecRaw = 0,      //!< the planes as they are
  kCodecDeflate = 1,  //!< each plane byte-shuffled (byte 0 of every value, then byte 1, ...), then one zlib stream
  kCodecZstd = 2,     //!< the same byte shuffle, then one zstd frame (from version 1.2)
};
//! What the writers use unless told otherwise (README, "Recordings": the measurement that chose it).
inline constexpr Codec kDefaultCodec = kCodecZstd;

//! Largest chunk payload for frames of `pixels` pixels: a frame's header plus its planes stored raw, with
//! room to spare (and never below the largest non-frame payload, the configuration).
constexpr uint32_t payloadBytesFor(uint32_t pixels) {
  const uint32_t f = kFrameHeaderBytes + rawFrameBytes(pixels) + 4096;
  return f > kConfigMaxBytes + 4096 ? f : kConfigMaxBytes + 4096;
}
//! The same bound for a camera that records native planes (what the black box plans its memory by).
constexpr uint32_t nativePayloadBytesFor(uint32_t pixels) {
  const uint32_t f = kFrameHeaderBytes + nativeFrameBytes(pixels) + 4096;
  return f > kConfigMaxBytes + 4096 ? f : kConfigMaxBytes + 4096;
}
//! Largest payload any reader accepts: a frame of the ceiling mode (cfg::kMaxFramePixels). A reader
//! sizes its buffers from the recording's INFO chunk, and refuses a chunk larger than that mode needs.
inline constexpr uint32_t kMaxPayloadBytes = payloadBytesFor(cfg::kMaxFramePixels);

enum class MarkReason : uint32_t { Manual = 0, DeadlineMiss = 1, TrackingLost = 2 };
const char* markReasonName(MarkReason r);

enum class StopReason : uint32_t { Closed = 0, SizeCap = 1, WriteError = 2 };
const char* stopReasonName(StopReason r);

// ---- little-endian field helpers --------------------------------------------------------------------
inline void put16(uint8_t* p, uint16_t v) {
  p[0] = uint8_t(v);
  p[1] = uint8_t(v >> 8);
}
inline void put32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}
inline void put64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = uint8_t(v >> (8 * i));
}
inline void putF32(uint8_t* p, float v) {
  uint32_t u;
  std::memcpy(&u, &v, 4);
  put32(p, u);
}
inline uint16_t get16(const uint8_t* p) { return uint16_t(p[0] | p[1] << 8); }
inline uint32_t get32(const uint8_t* p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
inline uint64_t get64(const uint8_t* p) { return uint64_t(get32(p)) | uint64_t(get32(p + 4)) << 32; }
inline float getF32(const uint8_t* p) {
  const uint32_t u = get32(p);
  float v;
  std::memcpy(&v, &u, 4);
  return v;
}

}  // namespace fw::rec
