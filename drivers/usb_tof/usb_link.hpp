// The seam between the USB ToF driver's state machine (tof_streamer) and the USB library: one device
// session's operations, with every library error already mapped to fw::Status. LibusbLink implements it
// over libusb-1.0; tests put a scripted fake behind it to drive the state machine without USB.
#pragma once

#include <cstddef>
#include <cstdint>

#include "firmware/base/status.hpp"

namespace drv::usbtof {

//! Receives the bulk IN stream, one completed transfer at a time, on the thread that calls pump().
class ChunkSink {
 public:
  virtual ~ChunkSink() = default;
  //! `short_packet`: the transfer ended before its buffer was full (a short or zero-length packet).
  virtual void onChunk(const uint8_t* data, size_t n, bool short_packet) = 0;
  //! A bulk transfer completed with an error other than unplug or cancel (it is resubmitted).
  virtual void onTransferError() = 0;
};

class UsbLink {
 public:
  virtual ~UsbLink() = default;
  //! Opens the `index`-th attached device with this VID/PID (enumeration order) and claims the interface.
  //! NotReady: no such device (fewer than index+1 attached); Busy: claimed elsewhere; Disconnected, IoError.
  virtual fw::Status open(uint16_t vid, uint16_t pid, uint32_t index) = 0;
  //! Vendor control request IN: reads up to `len` bytes into `data`; `got` = bytes received.
  //! InvalidArg when the device stalls the request (value out of range), Timeout, Disconnected, IoError.
  virtual fw::Status controlIn(uint8_t request, uint16_t value, uint8_t* data, uint16_t len, uint16_t& got,
                               uint32_t timeout_ms) = 0;
  //! Vendor control request OUT without data. Errors as controlIn.
  virtual fw::Status controlOut(uint8_t request, uint16_t value, uint32_t timeout_ms) = 0;
  //! Submits the ring of bulk IN transfers (buffers reserved at construction); chunks go to `sink`.
  virtual fw::Status startStreaming(ChunkSink& sink) = 0;
  //! Handles USB events for at most `timeout_ms`, delivering completed transfers to the sink.
  //! Disconnected once the device is gone.
  virtual fw::Status pump(uint32_t timeout_ms) = 0;
  //! Cancels the ring and waits at most `bound_ms` for every transfer to come back. Timeout when some did
  //! not (the link then refuses to reuse them until they do).
  virtual fw::Status stopStreaming(uint32_t bound_ms) = 0;
  //! USB port reset of the open device.
  virtual fw::Status resetDevice() = 0;
  //! Releases the interface and closes the device (no-op when closed).
  virtual void close() = 0;
  //! True (once) when a hotplug arrival of a matching device was seen since the last call. Links without
  //! hotplug support always return false; the state machine then relies on its retry timer (polling).
  virtual bool takeArrival() = 0;
};

}  // namespace drv::usbtof
