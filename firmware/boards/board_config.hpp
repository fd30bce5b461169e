// What `backreach run` configures: the application's settings (app::AppConfig) and the board's drivers.
// A board reads its part and hands the application the rest.
#pragma once

#include <cstdint>

#include "drivers/sim/fault_script.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "drivers/sim/sim_viewer.hpp"
#include "drivers/kinect2/kinect2_camera.hpp"
#include "drivers/usb_tof/usb_tof_camera.hpp"
#include "drivers/uvc_depth/uvc_depth_camera.hpp"
#include "drivers/v4l2/v4l2_camera.hpp"
#include "drivers/v4l2/v4l2_io.hpp"
#include "firmware/app/kiosk_app.hpp"
#include "render/egl_headless.hpp"
#include "render/kms_surface.hpp"

namespace boards {

using app::DisplayOutput;
using app::Slots;
using app::ThreadHang;
using drv::sim::kMaxSensorFaults;
using drv::sim::SensorFault;

struct BoardConfig : app::AppConfig {
  //! Where the ToF frames come from: the simulated camera (board sim), or the kiosk's camera through the
  //! driver `tof.driver` names (board kiosk; paced only): the USB camera module through libusb, or a UVC
  //! depth camera (Z16 over V4L2).
  enum class Tof : uint8_t { Sim, Usb, Uvc, Kinect2 } tof = Tof::Sim;
  drv::usbtof::StreamerConfig usb{};
  drv::uvc::UvcDepthConfig uvc{};
  kinect2::CameraConfig kinect2{};      //!< tof.driver = "kinect2"
  drv::v4l2::V4l2Io* uvc_io = nullptr;  //!< the UVC camera's system calls (null: the real ones; tests: emulated)
  //! The start-up calibration's current target (display coordinates) each time it changes, and -1 when the
  //! procedure is over, on the calibrating thread (null: none; tests: an emulated installer's hand).
  void (*calibration_target)(void* ctx, int index, hal::Vec3 target) = nullptr;
  void* calibration_target_ctx = nullptr;
  drv::sim::SimConfig sim{};
  drv::sim::SimViewerConfig viewer{};  //!< the simulated board's scripted viewer (when there is no webcam)
  //! The webcam and face tracker: a V4L2 device; null: the scripted viewer (sim) or the default viewing
  //! position (kiosk).
  const char* webcam_device = nullptr;
  drv::v4l2::V4l2Config webcam_v4l2{};
  drv::v4l2::V4l2Io* webcam_io = nullptr;  //!< the webcam's system calls (null: the real ones; tests: emulated)
  render::KmsConfig kms{};
  render::HeadlessConfig surface{};
  //! Sensor faults, put in front of the ToF camera (drivers/sim/fault_script.hpp); kFaceLost entries go to
  //! the application's renderer.
  uint32_t sensor_fault_count = 0;
  SensorFault sensor_faults[kMaxSensorFaults]{};
  // Health supervision: systemd's notify socket is used when NOTIFY_SOCKET is set; the others when named.
  const char* watchdog_device = nullptr;  //!< e.g. /dev/watchdog
  const char* gpio_chip = nullptr;        //!< e.g. /dev/gpiochip0, for the heartbeat and LED lines
  uint32_t heartbeat_offset = 0;
  uint32_t led_offset = 1;
  //! The installer's calibration before the game (start_calibration.hpp; `[calibration]` in the file).
  struct StartCalibration {
    bool on_start = false;
    uint32_t columns = 3, rows = 2;                 //!< targets per depth
    float depth_near_m = 0.0f, depth_far_m = 0.0f;  //!< a depth guide; both 0: on the glass
    float hold_s = 1.0f;
    float width_m = 0.0f, height_m = 0.0f;  //!< the targets' area; 0: the display's
    uint32_t strays = 0;
    float finger_radius_mm = 9.0f;
    const char* output = nullptr;  //!< the calibrated file; null: CONFIG.calibrated
  } calibration{};
};

}  // namespace boards
