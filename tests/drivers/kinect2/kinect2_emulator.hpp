// The Kinect v2 emulated for tests: the device side of the command transactions (bulk OUT 0x02 / IN 0x81)
// and of the isochronous depth stream (0x84), as a umockdev ioctl handler behind /dev/bus/usb/001/002, so
// that the real driver and the real libusb (Linux usbfs backend, isochronous URBs included) run against it
// unchanged. The process must run with umockdev's preload; create the emulator before libusb_init.
//
// Raw frames come from the sensor's forward model (kinect2_scene): the test scene rendered once at
// construction, and `cache_frames` - 1 variants of it with a block of pixels blanked; frame sequence s
// carries cached frame s % cache_frames, so a test can decode rawFrame(s) itself and compare. The device reports the model's
// P0 tables and camera parameters.
//
// The device checks the USB 3 link settings: a stream start before SET_ISOCH_DELAY, U1_ENABLE and
// U2_ENABLE (since the last port reset or replug) is refused (counted, the stream stays off).
//
// Faults are requested from the test's thread and applied by the handler thread at the next frame (or at
// once for unplug/replug/stall).
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <mutex>
#include <vector>

#include "drivers/kinect2/kinect2_format.hpp"

typedef struct _UMockdevTestbed UMockdevTestbed;
typedef struct _UMockdevIoctlBase UMockdevIoctlBase;
typedef struct _UMockdevIoctlClient UMockdevIoctlClient;
typedef struct _UMockdevIoctlData UMockdevIoctlData;

namespace emu {

struct Kinect2EmulatorConfig {
  const char* serial = "000123456789";
  uint16_t product_id = 0x02d8;
  uint32_t cache_frames = 2;
  uint32_t packet_bytes = 0x8400;  //!< payload of a full isochronous packet
  int64_t frame_interval_ns = 33'000'000;
};

struct Kinect2EmulatorStats {
  uint64_t frames_sent = 0;
  uint64_t commands = 0, stream_starts = 0, stream_stops = 0, port_resets = 0, claims = 0, alt_settings = 0;
  uint64_t iso_urbs = 0, iso_discards = 0, bulk_discards = 0;
  uint64_t unplugged_reaps = 0;  //!< reaps that told the driver the device is gone (an URB ended -ESHUTDOWN, or ENODEV)
  uint8_t depth_alt = 0;
  // The USB 3 link settings (default control pipe) since the last reset or replug.
  uint64_t controls = 0;              //!< control requests answered
  int32_t isoch_delay_ns = -1;        //!< SET_ISOCH_DELAY's value (-1: not set)
  bool u1_enabled = false, u2_enabled = false;
  uint64_t link_missing = 0;          //!< stream starts refused: the link settings were not all made
};

class Kinect2Emulator {
 public:
  explicit Kinect2Emulator(const Kinect2EmulatorConfig& config);
  ~Kinect2Emulator();
  Kinect2Emulator(const Kinect2Emulator&) = delete;
  Kinect2Emulator& operator=(const Kinect2Emulator&) = delete;

  bool ok() const { return ok_; }
  const char* error() const { return error_; }

  //! The raw frame (kinect2::kFrameBytes) sent with sequence `seq`.
  const std::vector<uint8_t>& rawFrame(uint32_t seq) const { return raw_[seq % raw_.size()]; }
  const std::vector<uint8_t>& p0Answer() const { return p0_; }
  const kinect2::DepthParams& params() const { return params_; }

  // ---- Faults ----------------------------------------------------------------------------------------
  //! URBs in flight complete with -ESHUTDOWN, later requests fail with ENODEV (no uevent: only the
  //! transfers see it).
  void unplug();
  //! Back, idle (stream off, link settings at their defaults).
  void replug();
  //! unplug() / replug() with the kernel's "remove" / "add" uevents, which libusb's hotplug monitor sees
  //! through umockdev's netlink emulation (the sysfs record stays).
  void unplugAndRemove();
  void replugAndAdd();
  void stall();    //!< the depth stream stops completing URBs until a port reset or a stream start
  void timeoutCommands(uint32_t n) { pending_cmd_timeouts_.fetch_add(n); }  //!< the next n commands go unanswered
  void dropPacket() { pending_drop_.fetch_add(1); }         //!< next frame: one packet reported failed (-EXDEV)
  void shortPacket() { pending_short_.fetch_add(1); }       //!< next frame: one packet cut short
  void missSubPacket() { pending_miss_.fetch_add(1); }      //!< next frame: one image never sent
  void corruptFooter() { pending_footer_.fetch_add(1); }    //!< next frame: one footer's length wrong
  void timeoutControls(uint32_t n) { pending_ctl_timeouts_.fetch_add(n); }  //!< the next n control requests go unanswered
  void stallControls(uint32_t n) { pending_ctl_stalls_.fetch_add(n); }      //!< the next n control requests stall
  void resetFaults();
  //! The link requests in the order received since the last reset: (request << 16 | value) for a control
  //! request, (0x100 << 16 | alt) for an alternate setting of the depth interface.
  std::vector<uint32_t> linkLog() const;

  Kinect2EmulatorStats stats() const;

 private:
  struct Urb {
    UMockdevIoctlData* data = nullptr;
    int status = 0;
    int actual = 0;
  };
  struct Packet {
    uint32_t off = 0, len = 0;
    int status = 0;
  };
  static int handleIoctlThunk(UMockdevIoctlBase* handler, UMockdevIoctlClient* client, void* self);
  bool handleIoctl(UMockdevIoctlClient* client);
  void handleCommand(const uint8_t* d, std::size_t n);
  bool fillIso(Urb& u);
  bool fillBulkIn(Urb& u);
  void handleControl(Urb& u);
  void clearLink();
  void nextFrame();
  void completeReap(UMockdevIoctlClient* client, UMockdevIoctlData* arg, Urb& u);
  int64_t nowNs() const;

  Kinect2EmulatorConfig config_;
  bool ok_ = false;
  char error_[160] = {};
  UMockdevTestbed* testbed_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
  std::vector<std::vector<uint8_t>> raw_;
  std::vector<uint8_t> p0_;
  kinect2::DepthParams params_{};

  mutable std::mutex mutex_;
  bool present_ = true;
  bool streaming_ = false;
  bool stalled_ = false;
  uint8_t alt_ = 0;
  std::deque<Urb> done_;
  std::deque<Urb> bulk_in_;
  std::deque<Urb> iso_;
  std::deque<Urb> control_;  // control requests left unanswered (a timeout fault)
  std::vector<uint32_t> link_log_;
  std::deque<std::vector<uint8_t>> answers_;
  std::vector<uint8_t> tx_;     // the frame's sub-packets
  std::vector<Packet> packets_;
  std::size_t next_packet_ = 0;
  uint32_t seq_ = 0;
  int64_t next_frame_ns_ = 0;
  Kinect2EmulatorStats stats_{};
  std::atomic<uint32_t> pending_cmd_timeouts_{0}, pending_drop_{0}, pending_short_{0}, pending_miss_{0},
      pending_footer_{0}, pending_ctl_timeouts_{0}, pending_ctl_stalls_{0};
};

}  // namespace emu
