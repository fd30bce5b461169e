// The USB ToF module emulated for tests: the device side of drivers/usb_tof/PROTOCOL.md as a umockdev ioctl
// handler behind /dev/bus/usb/001/001, so that the real driver and the real libusb (Linux usbfs backend) run
// against it unchanged. The process must run with umockdev's preload (umockdev-wrapper, or LD_PRELOAD of
// libumockdev-preload.so.0); create the emulator before libusb_init so that enumeration sees the device.
//
// Frames are rendered by drv::sim::SimTofCamera::render: a cache of `cache_frames` frames of the scripted
// scene, frame sequence s carrying cached frame s % cache_frames, so a consumer can check every frame it
// receives against expectedContentCrc(s) (no corrupted frame may ever get through).
//
// Faults are requested from the test's thread and applied by the handler thread at the next frame boundary
// (or at once for unplug/replug/stall). usbfs requests the device does not know are left unhandled, so
// umockdev fails them.
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <vector>

#include "drivers/usb_tof/tof_protocol.hpp"
#include "hal/tof_camera.hpp"

typedef struct _UMockdevTestbed UMockdevTestbed;
typedef struct _UMockdevIoctlBase UMockdevIoctlBase;
typedef struct _UMockdevIoctlClient UMockdevIoctlClient;
typedef struct _UMockdevIoctlData UMockdevIoctlData;

namespace emu {

struct EmulatorConfig {
  const char* serial = "BRT-EMU-0001";
  uint32_t cache_frames = 4;      //!< distinct rendered frames cycled through
  uint32_t first_scene_frame = 150;  //!< scene frame of cache slot 0 (the hand is present from ~99)
  uint32_t scene_frame_step = 40;    //!< scene frames between cache slots
  int64_t min_frame_interval_ns = 5'000'000;  //!< fastest frame rate (the configured period is not waited)
};

//! What the device saw, for assertions.
struct EmulatorStats {
  uint64_t frames_sent = 0;
  uint64_t starts = 0, stops = 0, vendor_resets = 0, port_resets = 0, claims = 0, clear_halts = 0;
  uint64_t stalled_requests = 0;  //!< control requests answered with a STALL (value out of range)
  uint64_t discards = 0;
  uint64_t unplugged_reaps = 0;  //!< reaps that told the driver the device is gone (an URB ended -ESHUTDOWN, or ENODEV)
  uint16_t integration_us = 0, modulation_100khz = 0, frame_period_ms = 0;
};

class TofEmulator {
 public:
  explicit TofEmulator(const EmulatorConfig& config);
  ~TofEmulator();
  TofEmulator(const TofEmulator&) = delete;
  TofEmulator& operator=(const TofEmulator&) = delete;

  //! False when the testbed or the handler could not be set up (the reason is in error()).
  bool ok() const { return ok_; }
  const char* error() const { return error_; }
  hal::TofDeviceInfo info() const { return info_; }

  //! Content CRC (drv::usbtof::frameContentCrc) of the frame sent with sequence `seq`.
  uint32_t expectedContentCrc(uint32_t seq) const { return cache_crc_[seq % cache_crc_.size()]; }

  // ---- Faults ----------------------------------------------------------------------------------------
  //! The device vanishes: URBs in flight complete with -ESHUTDOWN, every later request fails with ENODEV.
  void unplug();
  //! The device is back (stream stopped, configuration at its defaults).
  void replug();
  //! Unplug that also removes the device from sysfs, with a "remove" uevent (libusb's hotplug monitor sees it).
  void unplugAndRemove();
  //! Replug that adds the device back to sysfs with an "add" uevent: a hotplug arrival.
  void replugAndAdd();
  //! While set, cancelled (discarded) bulk URBs are never given back: a cancel that does not complete.
  void ignoreDiscards(bool on);
  //! The stream stops completing bulk URBs (they stay pending) until a port reset or a Start request.
  void stall();
  //! The next frame is cut short by a short packet after about a third of its payload.
  void injectShortPacket() { pending_short_.fetch_add(1); }
  //! The next frame has one payload byte flipped after its CRC was computed.
  void injectCrcError() { pending_crc_.fetch_add(1); }
  //! The next frame has one header byte flipped after the header CRC was computed.
  void injectHeaderCorruption() { pending_header_.fetch_add(1); }
  //! `bytes` of random bytes (a chance magic among them) go out before the next frame.
  void injectGarbage(uint32_t bytes) { pending_garbage_.fetch_add(bytes); }
  //! A CRC-valid header announcing an absurd payload length goes out before the next frame.
  void injectAbsurdLength() { pending_absurd_.fetch_add(1); }
  //! The sequence number jumps forward by `by` at the next frame.
  void injectSequenceJump(uint32_t by) { pending_jump_.fetch_add(by); }

  EmulatorStats stats() const;
  //! Back to a plugged, idle device with no fault pending (between tests).
  void resetFaults();

 private:
  struct Urb {
    UMockdevIoctlData* data = nullptr;  // the resolved usbdevfs_urb (a reference held)
    int status = 0;
    int actual = 0;
  };
  static int handleIoctlThunk(UMockdevIoctlBase* handler, UMockdevIoctlClient* client, void* self);
  bool handleIoctl(UMockdevIoctlClient* client);
  void handleControl(Urb& u);
  bool fillBulk(Urb& u);  // false: nothing to send now
  void nextFrame();
  int64_t nowNs() const;
  void completeReap(UMockdevIoctlClient* client, UMockdevIoctlData* arg, Urb& u);

  EmulatorConfig config_;
  bool ok_ = false;
  char error_[160] = {};
  UMockdevTestbed* testbed_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
  hal::TofDeviceInfo info_{};

  std::vector<std::vector<uint8_t>> cache_payload_;  // encoded payloads (all planes)
  std::vector<uint32_t> cache_crc_;

  mutable std::mutex mutex_;  // everything below: handler thread vs. the test's thread
  bool present_ = true;
  bool streaming_ = false;
  bool stalled_ = false;
  bool ignore_discards_ = false;
  std::deque<Urb> done_;     // completed (control, discarded, unplugged), reaped first
  std::deque<Urb> bulk_;     // pending bulk IN URBs, in submission order
  std::vector<uint8_t> tx_;  // the frame (and any injected bytes) being sent
  size_t tx_pos_ = 0;
  bool zlp_due_ = false;
  uint32_t seq_ = 0;
  uint64_t rng_ = 0x9e3779b97f4a7c15ull;
  int64_t t_start_ns_ = 0;
  int64_t next_frame_ns_ = 0;
  EmulatorStats stats_{};

  std::atomic<uint32_t> pending_short_{0}, pending_crc_{0}, pending_header_{0}, pending_garbage_{0},
      pending_absurd_{0}, pending_jump_{0};
};

}  // namespace emu
