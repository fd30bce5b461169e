// The USB ToF module's vendor protocol (PROTOCOL.md in this folder is the reference): control requests,
// the device-info block and the frame header on the bulk IN stream. Encoders are here too: the device side
// (the emulator in tests/drivers/usb_tof) and the host side share one definition of every byte.
//
// All multi-byte fields are little-endian on the wire. The decoders copy field by field from the byte
// buffer (no casts of packed structs), so they are correct on any host; the plane payload is copied
// directly into the frame's arrays, which needs a little-endian host (static_assert in tof_protocol.cpp).
#pragma once

#include <cstddef>
#include <cstdint>

#include "firmware/base/status.hpp"
#include "hal/tof_camera.hpp"
#include "hal/tof_frame.hpp"

namespace drv::usbtof {

// ---- USB identity and layout -----------------------------------------------------------------------
inline constexpr uint16_t kDefaultVid = 0x1209;  //!< pid.codes test VID; the product's module is configured
inline constexpr uint16_t kDefaultPid = 0xb7c0;
inline constexpr uint8_t kInterface = 0;
inline constexpr uint8_t kBulkInEndpoint = 0x81;
inline constexpr uint16_t kMaxPacketSize = 512;  //!< high-speed bulk

// ---- Control requests (vendor type, device recipient) -------------------------------------------------
inline constexpr uint8_t kRequestTypeIn = 0xc0;   //!< device-to-host | vendor | device
inline constexpr uint8_t kRequestTypeOut = 0x40;  //!< host-to-device | vendor | device
enum class Request : uint8_t {
  GetInfo = 0x01,             //!< IN, wLength = kInfoSize: the device-info block
  SetIntegrationTime = 0x02,  //!< OUT, wValue = integration time in microseconds
  SetModulation = 0x03,       //!< OUT, wValue = modulation frequency in units of 100 kHz
  SetFramePeriod = 0x04,      //!< OUT, wValue = frame period in milliseconds
  Start = 0x05,               //!< OUT: sequence restarts at 0, frames begin on the bulk IN endpoint
  Stop = 0x06,                //!< OUT: the stream ends after the frame in progress
  Reset = 0x07,               //!< OUT: sensor and stream reset; configuration returns to its defaults
};
// Limits of the configurable values; a request outside them is answered with a STALL.
inline constexpr uint16_t kIntegrationUsMin = 50, kIntegrationUsMax = 4000, kIntegrationUsDefault = 1000;
inline constexpr uint16_t kModulation100kHzMin = 50, kModulation100kHzMax = 400, kModulation100kHzDefault = 300;
inline constexpr uint16_t kFramePeriodMsMin = 10, kFramePeriodMsMax = 1000, kFramePeriodMsDefault = 45;

// ---- Device-info block (GetInfo) -----------------------------------------------------------------------
inline constexpr uint32_t kInfoMagic = 0x49545242;  //!< "BRTI"
inline constexpr uint16_t kInfoVersion = 1;
inline constexpr uint32_t kInfoSize = 64;
inline constexpr uint32_t kSerialBytes = 20;    //!< NUL-padded ASCII
inline constexpr uint32_t kFirmwareBytes = 12;  //!< NUL-padded ASCII

// ---- Frame header (bulk IN) ---------------------------------------------------------------------------
inline constexpr uint32_t kFrameMagic = 0x46545242;  //!< "BRTF": bytes 42 52 54 46 on the wire
inline constexpr uint16_t kFrameVersion = 1;
inline constexpr uint32_t kHeaderSize = 64;
//! Plane bits, in wire order: planes follow the header in increasing bit order, each width*height samples.
enum PlaneBit : uint32_t {
  kPlaneAmplitude = 1u << 0,  //!< uint16
  kPlaneDistance = 1u << 1,   //!< float32, metres (radial)
  kPlaneX = 1u << 2,          //!< float32, metres (camera coordinates)
  kPlaneY = 1u << 3,          //!< float32
  kPlaneZ = 1u << 4,          //!< float32
  kPlaneGrey = 1u << 5,       //!< uint16
};
inline constexpr uint32_t kPlaneCount = 6;
inline constexpr uint32_t kPlanesAll = 0x3f;
inline constexpr uint32_t kPlanesRequired = kPlaneX | kPlaneY | kPlaneZ;
//! Bytes per sample of plane i (bit i).
inline constexpr uint32_t kPlaneSampleBytes[kPlaneCount] = {2, 4, 4, 4, 4, 2};
//! The largest payload a valid header may announce: every plane at the HAL's ceiling mode
//! (cfg::kMaxFramePixels); a connected device's frames are further held to the mode it reported.
inline constexpr uint32_t kMaxPayloadBytes = cfg::kMaxFramePixels * 20u;

struct FrameHeader {
  uint32_t magic = kFrameMagic;
  uint16_t version = kFrameVersion;
  uint16_t header_size = kHeaderSize;
  uint32_t sequence = 0;      //!< +1 per frame since Start; wraps at 2^32
  uint32_t flags = 0;         //!< reserved, 0
  uint64_t timestamp_us = 0;  //!< sensor clock, middle of the exposure, microseconds
  uint16_t width = 0;
  uint16_t height = 0;
  uint32_t planes = 0;          //!< PlaneBit mask
  uint32_t payload_length = 0;  //!< bytes of plane data after the header
  uint32_t payload_crc = 0;     //!< zlib crc32 of the payload
  uint32_t header_crc = 0;      //!< zlib crc32 of header bytes 0..59
};

//! Payload bytes that `planes` at `width` x `height` occupy.
uint32_t payloadBytes(uint32_t planes, uint16_t width, uint16_t height);

//! Serialises `h` into 64 bytes, computing header_crc (h.header_crc is ignored).
void encodeHeader(const FrameHeader& h, uint8_t out[kHeaderSize]);
//! Parses 64 bytes. BadData when the header CRC does not match (the fields are still filled for logs).
fw::Status decodeHeader(const uint8_t in[kHeaderSize], FrameHeader& h);
//! Checks a CRC-valid header against the protocol's limits and the resolution the device reported.
//! BadData: wrong magic/version/size, resolution, unknown or missing planes, or a length that does not match.
fw::Status validateHeader(const FrameHeader& h, uint16_t expect_width, uint16_t expect_height);

//! Device info (GetInfo) on the wire.
void encodeInfo(const hal::TofDeviceInfo& info, uint8_t out[kInfoSize]);
//! BadData on a wrong magic/version/CRC, a resolution over the HAL's capacity, or non-finite intrinsics.
fw::Status decodeInfo(const uint8_t* in, uint32_t len, hal::TofDeviceInfo& info);

//! Device side: writes the planes of `frame` selected by `planes` in wire order into `out` (capacity `cap`)
//! and returns the byte count, or 0 when `cap` is too small. Used by the emulator and by tests.
uint32_t encodePayload(const hal::TofFrame& frame, uint32_t planes, uint8_t* out, uint32_t cap);

//! zlib crc32 continued from `crc` (start with 0).
uint32_t crc32Update(uint32_t crc, const uint8_t* data, size_t n);

//! CRC-32 of a frame's planes as the HAL holds them (all six, width*height each): a content fingerprint
//! that tests compare between what a device rendered and what the consumer received.
uint32_t frameContentCrc(const hal::TofFrame& frame);

}  // namespace drv::usbtof
