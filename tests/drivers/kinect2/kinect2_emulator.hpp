// The Kinect v2 emulated for tests: the device side of the command transactions (bulk OUT 0x02 / IN 0x81)
// and of the isochronous depth stream (0x84), on the usbfs emulation base (tests/drivers/usbfs_emulator.hpp:
// umockdev's ioctl handler behind /dev/bus/usb/001/001, the URB queues, plug and unplug), so that the real
// driver and the real libusb (isochronous URBs included) run against it unchanged.
//
// Raw frames come from the sensor's forward model (kinect2_scene): the test scene rendered once at
// construction, and `cache_frames` - 1 variants of it with a block of pixels blanked (or, when the config
// lists scenes, each of those rendered); frame sequence s carries cached frame s % (number cached), so a test can decode rawFrame(s) itself and compare. The device reports the
// model's P0 tables and camera parameters.
//
// The device records and checks the USB 3 link and power requests (drivers/kinect2/usb3_link.hpp): a
// stream start before SET_ISOCH_DELAY, SET_SEL, U1_ENABLE, U2_ENABLE and the video function's suspend and
// resume (since the last port reset or replug) is refused: counted, the stream stays off, and
// `missing_step` names the first request that was not made. A command while the video function is
// suspended is counted (answered all the same).
//
// Faults are requested from the test's thread and applied by the handler thread at the next frame (or at
// once for unplug/replug/stall).
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <ostream>
#include <vector>

#include "drivers/kinect2/kinect2_format.hpp"
#include "tests/drivers/kinect2/kinect2_scene.hpp"
#include "tests/drivers/usbfs_emulator.hpp"

namespace emu {

struct Kinect2EmulatorConfig {
  const char* serial = "000123456789";
  uint16_t product_id = 0x02d8;
  uint32_t cache_frames = 2;
  uint32_t packet_bytes = 0x8400;  //!< payload of a full isochronous packet
  int64_t frame_interval_ns = 33'000'000;
  //! Not empty: the cached frames are these scenes, each rendered by the forward model, instead of the test
  //! scene and its blanked variants (cache_frames is then unused). The first scene is the empty room: it is
  //! sent for the first `lead_frames` frames (time for the firmware to learn its background) after the
  //! construction and after each restartLead(), the others in turn otherwise. Needs two scenes at least.
  std::vector<kinect2_test::Scene> scenes;
  uint32_t lead_frames = 0;
};

//! A request of the link set-up as it came over the default pipe; an alternate setting is logged as the
//! SET_INTERFACE request it is on the wire (type 0x01, request 0x0B, value alt, index interface).
struct LinkRequest {
  uint8_t type = 0, request = 0;
  uint16_t value = 0, index = 0;
  bool operator==(const LinkRequest& o) const {
    return type == o.type && request == o.request && value == o.value && index == o.index;
  }
};
inline std::ostream& operator<<(std::ostream& os, const LinkRequest& r) {
  return os << "{type " << int{r.type} << ", request " << int{r.request} << ", value " << r.value << ", index "
            << r.index << "}";
}

struct Kinect2EmulatorStats {
  uint64_t frames_sent = 0;
  uint64_t commands = 0, stream_starts = 0, stream_stops = 0, port_resets = 0, claims = 0, alt_settings = 0;
  uint64_t iso_urbs = 0, iso_discards = 0, bulk_discards = 0;
  uint64_t unplugged_reaps = 0;  //!< reaps that told the driver the device is gone (an URB ended -ESHUTDOWN, or ENODEV)
  uint64_t closed_drops = 0;     //!< URBs dropped because the file that submitted them was closed first
  uint8_t depth_alt = 0;
  // The USB 3 link settings (default control pipe) since the last reset or replug.
  uint64_t controls = 0;        //!< control requests answered
  int32_t isoch_delay_ns = -1;  //!< SET_ISOCH_DELAY's value (-1: not set)
  bool u1_enabled = false, u2_enabled = false;
  int32_t sel_u1_us = -1, sel_u2_us = -1;                //!< SET_SEL's system exit latencies (-1: no SET_SEL received)
  int32_t sel_u1_pel = -1, sel_u2_pel = -1;              //!< and its path exit latencies
  uint64_t function_suspends = 0, function_resumes = 0;  //!< FUNCTION_SUSPEND with options 0x03 / 0x00
  bool function_suspended = false;
  uint64_t commands_while_suspended = 0;  //!< commands that came while the video function was suspended
  uint64_t link_missing = 0;              //!< stream starts refused: the link settings were not all made
  const char* missing_step = "";          //!< the first request missing at the last refused stream start
};

// unplug(), replug(), stall() and unplugAndRemove() / replugAndAdd() (the uevents only: the sysfs record
// stays) are the base's; a replug or a port reset takes the link settings back to their defaults.
class Kinect2Emulator : public UsbfsEmulator {
 public:
  explicit Kinect2Emulator(const Kinect2EmulatorConfig& config);
  ~Kinect2Emulator() override;

  //! The raw frame (kinect2::kFrameBytes) sent with sequence `seq` (without scenes in the config).
  const std::vector<uint8_t>& rawFrame(uint32_t seq) const { return raw_[seq % raw_.size()]; }
  const std::vector<uint8_t>& p0Answer() const { return p0_; }
  const kinect2::DepthParams& params() const { return params_; }

  // ---- Faults ----------------------------------------------------------------------------------------
  void timeoutCommands(uint32_t n) { pending_cmd_timeouts_.add(n); }  //!< the next n commands go unanswered
  void dropPacket() { pending_drop_.add(); }       //!< next frame: one packet reported failed (-EXDEV)
  void shortPacket() { pending_short_.add(); }     //!< next frame: one packet cut short
  void missSubPacket() { pending_miss_.add(); }    //!< next frame: one image never sent
  void corruptFooter() { pending_footer_.add(); }  //!< next frame: one footer's length wrong
  void timeoutControls(uint32_t n) { pending_ctl_timeouts_.add(n); }  //!< the next n control requests go unanswered
  void stallControls(uint32_t n) { pending_ctl_stalls_.add(n); }      //!< the next n control requests stall
  //! Every SET_SEL stalls (received and recorded, then refused), as some sensors do; until resetFaults().
  void refuseSel(bool on) { refuse_sel_.store(on); }
  void resetFaults();
  //! The device presents product id `pid` from the next enumeration on (its sysfs record rewritten).
  bool presentAs(uint16_t pid);
  //! The config's scenes: the empty room again for its lead_frames frames (a new run learns its background).
  void restartLead() { restart_lead_.store(true); }
  //! The link requests answered (or refused by refuseSel) in the order received since the last reset.
  std::vector<LinkRequest> linkLog() const;

  Kinect2EmulatorStats stats() const;

 private:
  struct Packet {
    uint32_t off = 0, len = 0;
    int status = 0;
  };
  bool onSubmit(Urb& u) override;
  bool reapPending(Urb& out) override;
  Discard onDiscard(unsigned long client_addr) override;
  void onPortReset() override;
  void onUnplug() override;
  void onReplug() override;
  void onDropClosed() override {
    dropClosed(bulk_in_);
    dropClosed(iso_);
    dropClosed(control_);
  }
  bool hasAltSettings() const override { return true; }
  bool onSetInterface(const usbdevfs_setinterface& si) override;
  void renderTestScene(const kinect2_test::Rays& rays);
  void handleCommand(const uint8_t* d, std::size_t n);
  bool fillIso(Urb& u);
  bool fillBulkIn(Urb& u);
  void handleControl(Urb& u);
  const char* missingLinkStep() const;  // nullptr: every link request made
  void clearLink();
  void clearStream();
  void nextFrame();

  Kinect2EmulatorConfig config_;
  std::vector<std::vector<uint8_t>> raw_;
  std::vector<uint8_t> p0_;
  kinect2::DepthParams params_{};

  // Under the base's mutex_:
  uint8_t alt_ = 0;
  std::deque<Urb> bulk_in_;
  std::deque<Urb> iso_;
  std::deque<Urb> control_;  // control requests left unanswered (a timeout fault)
  std::vector<LinkRequest> link_log_;
  std::atomic<bool> refuse_sel_{false};
  std::deque<std::vector<uint8_t>> answers_;
  std::vector<uint8_t> tx_;  // the frame's sub-packets
  std::vector<Packet> packets_;
  std::size_t next_packet_ = 0;
  uint32_t seq_ = 0;
  uint32_t lead_left_ = 0;    //!< frames of the empty room still to send before the others
  uint32_t scene_frame_ = 0;  //!< frames of the other scenes sent
  std::atomic<bool> restart_lead_{false};
  bool scene_mode_ = false;  //!< the config's scenes: a lead of the empty room, then the others
  int64_t next_frame_ns_ = 0;
  Kinect2EmulatorStats stats_{};
  PendingFault pending_cmd_timeouts_, pending_drop_, pending_short_, pending_miss_, pending_footer_,
      pending_ctl_timeouts_, pending_ctl_stalls_;
};

}  // namespace emu
