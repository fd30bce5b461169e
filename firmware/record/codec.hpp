// Encoding and decoding of the recording's chunk payloads (FORMAT.md): device info, configuration,
// frames (byte-shuffled planes in one zstd frame or zlib stream, or raw when that is not smaller), eye
// positions, trigger marks and the end totals. The zlib and zstd states are created once (start-up; zstd's
// in a fixed workspace it never grows); encode() and decode() then make no heap allocation and do bounded
// work (one frame, output capped at the buffer given).
#pragma once

#include <zlib.h>
// The static-context calls (ZSTD_initStaticCCtx, ZSTD_estimateCCtxSize) are in the experimental section;
// Debian's libzstd exports them, and the package pins the library version it was built with.
#define ZSTD_STATIC_LINKING_ONLY
#include <zstd.h>

#include <cstddef>
#include <cstdint>
#include <memory>

#include "firmware/base/status.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/record/format.hpp"
#include "hal/tof_camera.hpp"
#include "hal/tof_frame.hpp"
#include "rt_pipeline/scene.hpp"
#include "rt_pipeline/types.hpp"

namespace fw::rec {

//! zlib's CRC-32 of `n` bytes.
uint32_t crc32Of(const uint8_t* p, size_t n);

// ---- small fixed-size payloads ------------------------------------------------------------------
void encodeInfo(const hal::TofDeviceInfo& info, uint8_t out[kInfoBytes]);
Status decodeInfo(const uint8_t* p, uint32_t n, hal::TofDeviceInfo& info, fw::ErrorText* err);

void encodeEyes(const rt::EyePositions& e, uint8_t out[kEyesBytes]);
Status decodeEyes(const uint8_t* p, uint32_t n, rt::EyePositions& e, fw::ErrorText* err);

struct Mark {
  MarkReason reason = MarkReason::Manual;
  uint32_t seq = 0;         //!< sequence number of the frame that triggered it
  int64_t t_ns = 0;         //!< its capture time
  uint32_t pre_frames = 0;  //!< frames in the dump before the trigger frame (black box)
  uint32_t post_frames = 0;
};
void encodeMark(const Mark& m, uint8_t out[kMarkBytes]);
Status decodeMark(const uint8_t* p, uint32_t n, Mark& m, fw::ErrorText* err);

//! Totals of a recording, as its writer counted them.
struct EndTotals {
  uint32_t frames = 0;   //!< frame chunks written
  uint32_t eyes = 0;     //!< eye chunks written
  uint32_t dropped = 0;  //!< frames the feeding side could not hand over (ring full)
  uint32_t refused = 0;  //!< frames not written because the size cap was reached
  uint64_t bytes = 0;    //!< file size including this chunk
  StopReason stop = StopReason::Closed;
  uint32_t file_index = 0;  //!< position in a rotated series (0 = first file)
  uint32_t reserved = 0;
};
void encodeEnd(const EndTotals& t, uint8_t out[kEndBytes]);
Status decodeEnd(const uint8_t* p, uint32_t n, EndTotals& t, fw::ErrorText* err);

//! The identity of the build that wrote a recording (BILD): what a replay compares with its own.
struct BuildStamp {
  char firmware_version[16] = {};  //!< NUL-terminated
  char arch[16] = {};              //!< "x86_64", "aarch64"
  char fp_rules[64] = {};          //!< the floating-point build rules (BACKREACH_FP_RULES)
  uint64_t config_hash = 0;        //!< configHash() of the CONF payload written with it
};
//! This build's stamp for a CONF payload.
BuildStamp ownBuildStamp(const uint8_t* conf, uint32_t conf_bytes);
void encodeBuild(const BuildStamp& b, uint8_t out[kBuildBytes]);
Status decodeBuild(const uint8_t* p, uint32_t n, BuildStamp& b, fw::ErrorText* err);
//! FNV-1a (64-bit) over a CONF payload: the configuration's hash.
uint64_t configHash(const uint8_t* conf, uint32_t n);

// ---- configuration ------------------------------------------------------------------------------
//! The pipeline parameters as "key=value\n" lines after a 4-byte version header. Floats are written with
//! 9 significant digits, which reads back to the same float bit for bit. Returns the payload size, 0 when
//! `cap` is too small.
uint32_t encodeConfig(const rt::PipelineParams& p, uint8_t* out, uint32_t cap);
//! Strict: an unknown key, a malformed or out-of-type value, or another config version is BadData naming
//! the line and key; keys absent from the text keep this build's defaults and are counted in `missing`.
Status decodeConfig(const uint8_t* p, uint32_t n, rt::PipelineParams& out, uint32_t* missing, fw::ErrorText* err);

// ---- frames -------------------------------------------------------------------------------------
//! Fields of a frame chunk besides its planes.
struct FrameMeta {
  uint32_t seq = 0;
  int64_t t_capture_ns = 0;
  int64_t t_receive_ns = 0;  //!< when the I/O side handed the frame over (monotonic)
  uint16_t width = 0, height = 0;
  uint8_t planes = 0;  //!< bit i: Plane i present
  uint8_t codec = kCodecRaw;
  hal::TofIntrinsics intrinsics{};
  float depth_unit_mm = 0;  //!< of the depth counts (native frames)
  uint32_t raw_bytes = 0;
  uint32_t coded_bytes = 0;
};

//! Bytes of the planes in `mask` for `pixels` pixels.
uint32_t planeBytes(uint8_t mask, uint32_t pixels);
//! The planes a recording stores for a view: its native ones (depth counts, amplitude as u16 or u8, grey)
//! when the view has depth counts, else the float planes present (x, y and z must be; the others may be null).
uint8_t planesOf(const hal::TofFrameView& f);
//! Whether a plane mask is one a frame chunk may carry: x, y, z without depth counts, or depth counts
//! without the planes made from them; one amplitude plane at most.
bool planeMaskValid(uint8_t mask);

class FrameEncoder {
 public:
  //! `codec`: kCodecZstd or kCodecDeflate; `level`: its level (zlib 1..9, zstd 1..19); 0 stores every frame
  //! raw. Allocates the compressor's state (zstd's whole workspace for that level, once).
  explicit FrameEncoder(int level, Codec codec = kDefaultCodec);
  //! Start-up only: the shuffle buffer for frames of up to `max_pixels` pixels (cfg::kMaxFramePixels at
  //! most). InvalidArg beyond the ceiling, NoSpace when memory ran out.
  Status reserve(uint32_t max_pixels);
  uint32_t maxPixels() const { return max_pixels_; }
  ~FrameEncoder();
  FrameEncoder(const FrameEncoder&) = delete;
  FrameEncoder& operator=(const FrameEncoder&) = delete;
  bool ok() const { return ok_; }
  //! Writes the frame chunk's payload into `out` (at most `cap` bytes). Returns its size; 0 when the view
  //! is unusable (no x/y/z, more pixels than reserve() allowed) or `cap` cannot hold even the raw form.
  uint32_t encode(const hal::TofFrameView& f, int64_t t_receive_ns, uint8_t* out, uint32_t cap);

 private:
  uint32_t compress(uint32_t raw, uint8_t* data);
  z_stream zs_{};
  ZSTD_CCtx* zc_ = nullptr;  // in zc_mem_, never resized
  std::unique_ptr<uint8_t[]> zc_mem_;
  bool ok_ = false;
  int level_;
  Codec codec_;
  uint32_t max_pixels_ = 0;
  std::unique_ptr<uint8_t[]> shuffled_;
};

class FrameDecoder {
 public:
  FrameDecoder();
  ~FrameDecoder();
  FrameDecoder(const FrameDecoder&) = delete;
  FrameDecoder& operator=(const FrameDecoder&) = delete;
  bool ok() const { return ok_; }
  //! Start-up only, as FrameEncoder::reserve.
  Status reserve(uint32_t max_pixels);
  uint32_t maxPixels() const { return max_pixels_; }
  //! Decodes a frame chunk's payload into `out` (planes absent from the chunk are zeroed) and `meta`.
  //! BadData naming the field for anything inconsistent: sizes, plane mask, codec, a zlib stream that does
  //! not inflate to exactly the declared size, a frame larger than reserve() allowed or `out` holds.
  //! A native frame (depth counts) gets its x, y, z and distance from fw::backProjectImage, as its driver's.
  Status decode(const uint8_t* p, uint32_t n, hal::TofFrame& out, FrameMeta& meta, fw::ErrorText* err);

 private:
  z_stream zs_{};
  ZSTD_DCtx* zd_ = nullptr;  // in zd_mem_
  std::unique_ptr<uint8_t[]> zd_mem_;
  bool ok_ = false;
  uint32_t max_pixels_ = 0;
  std::unique_ptr<uint8_t[]> shuffled_;
};

//! A view of `f` with the planes that `planes` lacks set to null (how the frame looked when recorded).
hal::TofFrameView viewOf(const hal::TofFrame& f, uint8_t planes);

}  // namespace fw::rec
