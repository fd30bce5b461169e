// The kiosk board: the ToF driver the configuration names (`tof.driver`), behind the sensor fault script
// (empty unless faults are asked for), and the shared webcam, supervision outputs and display. The kiosk's
// camera runs paced only (its frames come at the camera's rate).
//
// Adding a ToF driver: one factory below and one row in kTofDrivers (and its name in the configuration's
// tof.driver choices).
#include <cstdio>
#include <memory>

#include "drivers/kinect2/kinect2_camera.hpp"
#include "drivers/sim/fault_script.hpp"
#include "drivers/usb_tof/usb_tof_camera.hpp"
#include "drivers/uvc_depth/uvc_depth_camera.hpp"
#include "drivers/v4l2/v4l2_io.hpp"
#include "firmware/boards/board.hpp"

namespace boards {
namespace {

//! One ToF driver as the kiosk builds it: the camera, its frame mode, its heartbeat and link counters.
class TofDriver {
 public:
  virtual ~TofDriver() = default;
  virtual hal::TofCamera& camera() = 0;
  virtual void setHeartbeat(void (*beat)(void*), void* ctx) = 0;
  virtual void link(uint64_t* lost, uint64_t* back) const = 0;
  uint16_t width = 0, height = 0;  //!< the frame mode reserved for it
};

class UsbDriver final : public TofDriver {
 public:
  UsbDriver(const BoardConfig& c, hal::Clock& clock) : cam_(c.usb, drv::usbtof::LibusbLinkParams{}, clock) {
    width = c.usb.max_width;
    height = c.usb.max_height;
  }
  hal::TofCamera& camera() override { return cam_; }
  void setHeartbeat(void (*beat)(void*), void* ctx) override { cam_.setHeartbeat(beat, ctx); }
  void link(uint64_t* lost, uint64_t* back) const override {
    const drv::usbtof::CounterSnapshot u = cam_.counters();
    *lost = u.disconnects;
    *back = u.reconnects;
  }
  drv::usbtof::UsbTofCamera cam_;
};

class UvcDriver final : public TofDriver {
 public:
  UvcDriver(const BoardConfig& c, hal::Clock& clock) : cam_(c.uvc_io ? *c.uvc_io : sys_io_, clock, c.uvc) {
    // Reserved once for the configured mode: the camera's chosen mode is the nearest one that fits.
    width = static_cast<uint16_t>(c.uvc.width);
    height = static_cast<uint16_t>(c.uvc.height);
  }
  hal::TofCamera& camera() override { return cam_; }
  void setHeartbeat(void (*beat)(void*), void* ctx) override { cam_.setHeartbeat(beat, ctx); }
  void link(uint64_t*, uint64_t*) const override {}
  drv::v4l2::SystemIo sys_io_;  // before cam_, which holds a reference to it
  drv::uvc::UvcDepthCamera cam_;
};

class Kinect2Driver final : public TofDriver {
 public:
  Kinect2Driver(const BoardConfig& c, hal::Clock& clock) : cam_(c.kinect2, clock) {
    // The decoder's grid: 512 x 424, or 256 x 212 decimated.
    width = c.kinect2.decimate ? kinect2::kWidth / 2 : kinect2::kWidth;
    height = c.kinect2.decimate ? kinect2::kHeight / 2 : kinect2::kHeight;
  }
  hal::TofCamera& camera() override { return cam_; }
  void setHeartbeat(void (*beat)(void*), void* ctx) override { cam_.setHeartbeat(beat, ctx); }
  void link(uint64_t* lost, uint64_t* back) const override {
    const kinect2::CameraCounters k = cam_.counters();
    *lost = k.disconnects + k.stalls;
    *back = k.reconnects;
  }
  kinect2::Kinect2Camera cam_;
};

fw::Status makeKinect2(const BoardConfig& c, hal::Clock& clock, std::unique_ptr<TofDriver>* out, fw::ErrorText* what) {
  if (kinect2::validateConfig(c.kinect2) != fw::Status::Ok) {
    return fw::fail(what, fw::Status::InvalidArg, "Kinect v2 settings out of range (drivers/kinect2/README.md)");
  }
  *out = std::make_unique<Kinect2Driver>(c, clock);
  return fw::Status::Ok;
}

fw::Status makeUsb(const BoardConfig& c, hal::Clock& clock, std::unique_ptr<TofDriver>* out, fw::ErrorText* what) {
  if (drv::usbtof::validateConfig(c.usb) != fw::Status::Ok) {
    return fw::fail(what, fw::Status::InvalidArg,
                    "USB camera settings out of the protocol's limits (drivers/usb_tof/PROTOCOL.md)");
  }
  *out = std::make_unique<UsbDriver>(c, clock);
  return fw::Status::Ok;
}

fw::Status makeUvc(const BoardConfig& c, hal::Clock& clock, std::unique_ptr<TofDriver>* out, fw::ErrorText* what) {
  if (drv::uvc::validateConfig(c.uvc, what) != fw::Status::Ok) return fw::Status::InvalidArg;
  *out = std::make_unique<UvcDriver>(c, clock);
  return fw::Status::Ok;
}

struct TofDriverEntry {
  BoardConfig::Tof kind;
  const char* name;  //!< as tof.driver names it
  fw::Status (*make)(const BoardConfig& c, hal::Clock& clock, std::unique_ptr<TofDriver>* out, fw::ErrorText* what);
};

constexpr TofDriverEntry kTofDrivers[] = {
    {BoardConfig::Tof::Usb,     "usb",     &makeUsb    },
    {BoardConfig::Tof::Uvc,     "uvc",     &makeUvc    },
    {BoardConfig::Tof::Kinect2, "kinect2", &makeKinect2},
};

class KioskBoard final : public Board {
 public:
  fw::Status init(const BoardConfig& config, fw::ErrorText* what) override {
    if (what) what->clear();
    const TofDriverEntry* entry = nullptr;
    for (const TofDriverEntry& e : kTofDrivers)
      if (e.kind == config.tof) entry = &e;
    if (!entry) {
      return fw::fail(what, fw::Status::InvalidArg, "the kiosk has no such ToF driver");
    }
    if (!config.paced) {
      return fw::fail(what, fw::Status::InvalidArg, "the %s camera runs paced only",
                      config.tof == BoardConfig::Tof::Usb   ? "USB"
                      : config.tof == BoardConfig::Tof::Uvc ? "UVC depth"
                                                            : entry->name);
    }
    FW_TRY(entry->make(config, clock_, &driver_, what));
    uvc_ = config.tof == BoardConfig::Tof::Uvc ? &static_cast<UvcDriver*>(driver_.get())->cam_ : nullptr;
    usb_ = config.tof == BoardConfig::Tof::Usb ? &static_cast<UsbDriver*>(driver_.get())->cam_ : nullptr;
    kinect2_ = config.tof == BoardConfig::Tof::Kinect2 ? &static_cast<Kinect2Driver*>(driver_.get())->cam_ : nullptr;
    faults_ = std::make_unique<drv::sim::FaultyTofCamera>(driver_->camera(), nullptr, clock_, config.sim.seed);
    FW_TRY(faults_->init(config.sensor_faults, config.sensor_fault_count, driver_->width, driver_->height, what));
    FW_TRY(initCommon(config, *faults_, driver_->width, driver_->height, what));
    app::Hal& h = *hal_;
    h.board = this;
    h.set_tof_heartbeat = [](void* b, void (*beat)(void*), void* ctx) {
      static_cast<KioskBoard*>(b)->driver_->setHeartbeat(beat, ctx);
    };
    h.tof_link = [](void* b, uint64_t* lost, uint64_t* back) {
      const KioskBoard* k = static_cast<KioskBoard*>(b);
      k->driver_->link(lost, back);
      const drv::sim::FaultCounters c = k->faults_->counters();
      *lost += c.disconnects;
      *back += c.reconnects;
    };
    return fw::Status::Ok;
  }

  drv::usbtof::CounterSnapshot usbCounters() const override {
    return usb_ ? usb_->counters() : drv::usbtof::CounterSnapshot{};
  }
  const drv::uvc::UvcDepthCamera* uvcCamera() const override { return uvc_; }
  const kinect2::Kinect2Camera* kinect2Camera() const override { return kinect2_; }
  uint64_t sensorFrames() const override { return 0; }
  SimCameraCounters cameraCounters() const override { return cameraCountersOf(faults_.get()); }

 private:
  std::unique_ptr<TofDriver> driver_;
  std::unique_ptr<drv::sim::FaultyTofCamera> faults_;
  drv::usbtof::UsbTofCamera* usb_ = nullptr;
  drv::uvc::UvcDepthCamera* uvc_ = nullptr;
  kinect2::Kinect2Camera* kinect2_ = nullptr;
};

}  // namespace

std::unique_ptr<Board> makeKioskBoard() { return std::make_unique<KioskBoard>(); }

}  // namespace boards
