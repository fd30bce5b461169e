// The USB ToF module emulated for tests: the device side of drivers/usb_tof/PROTOCOL.md (its control
// requests and its bulk IN stream) on the usbfs emulation base (tests/drivers/usbfs_emulator.hpp: umockdev's
// ioctl handler behind /dev/bus/usb/001/001, the URB queues, plug and unplug), so that the real driver and
// the real libusb run against it unchanged.
//
// Frames are rendered by drv::sim::SimTofCamera::render: a cache of `cache_frames` frames of the scripted
// scene, frame sequence s carrying cached frame s % cache_frames, so a consumer can check every frame it
// receives against expectedContentCrc(s) (no corrupted frame may ever get through).
//
// Faults are requested from the test's thread and applied by the handler thread at the next frame boundary
// (or at once for unplug/replug/stall).
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

#include "drivers/usb_tof/tof_protocol.hpp"
#include "hal/tof_camera.hpp"
#include "tests/drivers/usbfs_emulator.hpp"

namespace emu {

struct EmulatorConfig {
  const char* serial = "BRT-EMU-0001";
  uint32_t cache_frames = 4;                  //!< distinct rendered frames cycled through
  uint32_t first_scene_frame = 150;           //!< scene frame of cache slot 0 (the hand is present from ~99)
  uint32_t scene_frame_step = 40;             //!< scene frames between cache slots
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

// unplug(), replug(), stall() and, with the sysfs record removed and added back, unplugAndRemove() and
// replugAndAdd() are the base's.
class TofEmulator : public UsbfsEmulator {
 public:
  explicit TofEmulator(const EmulatorConfig& config);
  ~TofEmulator() override;

  hal::TofDeviceInfo info() const { return info_; }

  //! Content CRC (drv::usbtof::frameContentCrc) of the frame sent with sequence `seq`.
  uint32_t expectedContentCrc(uint32_t seq) const { return cache_crc_[seq % cache_crc_.size()]; }

  // ---- Faults ----------------------------------------------------------------------------------------
  //! While set, cancelled (discarded) bulk URBs are never given back: a cancel that does not complete.
  void ignoreDiscards(bool on);
  //! The next frame is cut short by a short packet after about a third of its payload.
  void injectShortPacket() { pending_short_.add(); }
  //! The next frame has one payload byte flipped after its CRC was computed.
  void injectCrcError() { pending_crc_.add(); }
  //! The next frame has one header byte flipped after the header CRC was computed.
  void injectHeaderCorruption() { pending_header_.add(); }
  //! `bytes` of random bytes (a chance magic among them) go out before the next frame.
  void injectGarbage(uint32_t bytes) { pending_garbage_.add(bytes); }
  //! A CRC-valid header announcing an absurd payload length goes out before the next frame.
  void injectAbsurdLength() { pending_absurd_.add(); }
  //! The sequence number jumps forward by `by` at the next frame.
  void injectSequenceJump(uint32_t by) { pending_jump_.add(by); }

  EmulatorStats stats() const;
  //! Back to a plugged, idle device with no fault pending (between tests).
  void resetFaults();

 private:
  bool onSubmit(Urb& u) override;
  bool reapPending(Urb& out) override;
  void onDropClosed() override { dropClosed(bulk_); }
  Discard onDiscard(unsigned long client_addr) override;
  void onPortReset() override;
  void onUnplug() override;
  void handleControl(Urb& u);
  bool fillBulk(Urb& u);  // false: nothing to send now
  void nextFrame();
  void clearTx();

  EmulatorConfig config_;
  hal::TofDeviceInfo info_{};

  std::vector<std::vector<uint8_t>> cache_payload_;  // encoded payloads (all planes)
  std::vector<uint32_t> cache_crc_;

  // Under the base's mutex_:
  bool ignore_discards_ = false;
  std::deque<Urb> bulk_;     // pending bulk IN URBs, in submission order
  std::vector<uint8_t> tx_;  // the frame (and any injected bytes) being sent
  size_t tx_pos_ = 0;
  bool zlp_due_ = false;
  uint32_t seq_ = 0;
  uint64_t rng_ = 0x9e3779b97f4a7c15ull;
  int64_t t_start_ns_ = 0;
  int64_t next_frame_ns_ = 0;
  EmulatorStats stats_{};

  PendingFault pending_short_, pending_crc_, pending_header_, pending_garbage_, pending_absurd_, pending_jump_;
};

}  // namespace emu
