// UsbLink over libusb-1.0 (Linux usbfs backend). libusb types stay in libusb_link.cpp.
//
// Memory: init() reserves the ring (libusb_alloc_transfer structs and one contiguous buffer carved into
// `transfers` pieces); nothing of ours is allocated afterwards. libusb itself allocates on the I/O thread:
// libusb_get_device_list/open on each connect attempt, and (libusb 1.0.26) one calloc of the usbfs URB per
// libusb_submit_transfer; tests/drivers/usb_tof measures it. The consumer's thread never enters libusb.
//
// Threads: every method on the driver's I/O thread; transfer callbacks run inside pump()/stopStreaming().
#pragma once

#include <cstdint>
#include <memory>

#include "drivers/libusb/libusb_hotplug.hpp"
#include "drivers/usb_tof/tof_protocol.hpp"
#include "drivers/usb_tof/usb_link.hpp"

struct libusb_context;
struct libusb_device_handle;
struct libusb_transfer;
struct libusb_device;

namespace drv::usbtof {

struct LibusbLinkParams {
  uint32_t transfers = 8;               //!< bulk IN transfers in flight
  uint32_t transfer_bytes = 64 * 1024;  //!< each; a multiple of the 512-byte packet size
  uint16_t hotplug_vid = kDefaultVid;   //!< arrivals of this VID/PID cut the reconnect backoff short
  uint16_t hotplug_pid = kDefaultPid;
};

class LibusbLink final : public UsbLink {
 public:
  static constexpr uint32_t kMaxTransfers = 32;
  explicit LibusbLink(const LibusbLinkParams& params);
  ~LibusbLink() override;
  LibusbLink(const LibusbLink&) = delete;
  LibusbLink& operator=(const LibusbLink&) = delete;

  //! libusb_init, the ring's reservation, and a hotplug arrival callback where libusb supports hotplug.
  //! InvalidArg for ring sizes out of range, IoError when libusb cannot start.
  fw::Status init();
  bool hotplugSupported() const { return hotplug_.active(); }

  fw::Status open(uint16_t vid, uint16_t pid, uint32_t index) override;
  fw::Status controlIn(uint8_t request, uint16_t value, uint8_t* data, uint16_t len, uint16_t& got,
                       uint32_t timeout_ms) override;
  fw::Status controlOut(uint8_t request, uint16_t value, uint32_t timeout_ms) override;
  fw::Status startStreaming(ChunkSink& sink) override;
  fw::Status pump(uint32_t timeout_ms) override;
  fw::Status stopStreaming(uint32_t bound_ms) override;
  fw::Status resetDevice() override;
  void close() override;
  bool takeArrival() override;

  //! libusb_submit_transfer calls made so far (for the allocation-per-submit measurement).
  uint64_t submits() const { return submits_; }
  uint32_t inFlight() const { return in_flight_; }

 private:
  struct Slot {
    LibusbLink* owner = nullptr;
    libusb_transfer* xfer = nullptr;
    uint8_t* buf = nullptr;
    bool in_flight = false;
  };
  static void transferCallback(libusb_transfer* t);
  void onTransfer(Slot& slot);
  bool submit(Slot& slot);
  void refill();

  LibusbLinkParams params_;
  libusb_context* ctx_ = nullptr;
  libusb_device_handle* handle_ = nullptr;
  bool claimed_ = false;
  drv::libusb::HotplugWatch hotplug_;

  std::unique_ptr<uint8_t[]> ring_mem_;
  Slot slots_[kMaxTransfers];
  uint32_t in_flight_ = 0;
  bool streaming_ = false;
  bool gone_ = false;
  bool halted_ = false;
  ChunkSink* sink_ = nullptr;
  uint64_t submits_ = 0;
};

}  // namespace drv::usbtof
