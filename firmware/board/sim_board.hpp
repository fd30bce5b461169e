// The simulated board: the firmware's frame path wired to the simulated ToF camera, as `backreach run
// --board sim` runs it.
//
//   sim ToF I/O thread --(LatestSlot<TofFrame>)--> RT executive: acquire -> detect (pixels, knn, outliers,
//   cluster, hand_box) -> publish scene --(LatestSlot<SceneSnapshot>)--> consumers;
//   deadline-miss records --(SpscRing)--> logger thread -> deadline log file, journal summaries.
//
// Paced, the I/O thread renders frame i ahead of time and hands it over at its capture time t0 + i * 45 ms,
// as a camera's transfer completes; the executive's releases sit `release_offset` after each capture.
// Unpaced (as fast as possible), the executive's frame source renders frame k before frame k is released,
// so both modes see the same frames and give the same hand boxes. Faults (sensor frames dropped or handed
// over late; stages stalled) are injected for tests and maintainers.
//
// Memory: the board is large (frames, pipeline, histograms): create it once with std::make_unique at start.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/base/latest_slot.hpp"
#include "firmware/base/status.hpp"
#include "drivers/linux/gpiod_line.hpp"
#include "drivers/linux/linux_watchdog.hpp"
#include "drivers/linux/systemd_notifier.hpp"
#include "firmware/log/miss_log_writer.hpp"
#include "firmware/record/black_box.hpp"
#include "firmware/record/recorder.hpp"
#include "drivers/sim/sim_scene.hpp"
#include "drivers/sim/sim_viewer.hpp"
#include "drivers/usb_tof/usb_tof_camera.hpp"
#include "drivers/uvc_depth/uvc_depth_camera.hpp"
#include "drivers/v4l2/v4l2_camera.hpp"
#include "drivers/v4l2/v4l2_io.hpp"
#include "hal/tof_frame.hpp"
#include "render/contact_sheet.hpp"
#include "render/egl_headless.hpp"
#include "render/kms_surface.hpp"
#include "render/projection.hpp"
#include "render/renderer.hpp"
#include "render/y4m_writer.hpp"
#include "rt_pipeline/exec/executive.hpp"
#include "rt_pipeline/face/face_service.hpp"
#include "rt_pipeline/exec/rt_thread.hpp"
#include "rt_pipeline/health/supervisor.hpp"
#include "rt_pipeline/physics/physics_stage.hpp"
#include "rt_pipeline/pipeline.hpp"
#include "rt_pipeline/scene.hpp"

namespace board {

//! A thread whose heartbeat stops at an executive frame (a hang, as the supervisor sees it).
struct ThreadHang {
  char thread[16] = {};  //!< executive, tof_io, logger
  uint64_t frame = 0;
};

//! Sensor-side faults, applied by the ToF I/O side of the simulated board:
//!   kDrop    the sensor delivers nothing for `count` frames;
//!   kDelay   frames are handed over `delay_ns` late;
//!   kUnplug  the camera is unplugged for `count` frames: nothing arrives, the board counts a disconnect,
//!            and on the reconnect it relearns the background (the camera may have been moved);
//!   kBad     `count` damaged frames are handed over (alternately: wrong geometry or a torn header, which
//!            the acquire stage rejects and counts; every pixel invalid; full-amplitude noise at random
//!            depths, which the pipeline must bear within its point budget);
//!   kFaceLost the viewer's face is lost for `count` executive frames (the renderer's eyes fall back to
//!            the default viewing position, tracked = 0).
struct SensorFault {
  enum Kind : uint8_t { kDrop, kDelay, kUnplug, kBad, kFaceLost } kind = kDrop;
  uint64_t first_frame = 0;  //!< sensor frame index (kFaceLost: executive frame)
  uint32_t count = 1;        //!< consecutive frames affected
  int64_t delay_ns = 0;      //!< kDelay: handed over this late
  uint64_t every = 0;        //!< again every this many frames (0: once); at least `count`
};

//! Where the rendered frames go. None: no renderer unless a video or snapshots are asked for.
enum class DisplayOutput : uint8_t { None, Headless, Kms };

inline constexpr uint32_t kMaxSensorFaults = 32;

struct SimBoardConfig {
  //! Where the ToF frames come from: the simulated camera, or the USB camera module through libusb (the
  //! kiosk; paced only). The camera's pose relative to the display is the kiosk's calibrated default.
  //! Uvc: a UVC depth camera (Z16 over V4L2, drivers/uvc_depth; paced only).
  enum class Tof : uint8_t { Sim, Usb, Uvc } tof = Tof::Sim;
  drv::usbtof::StreamerConfig usb{};
  drv::uvc::UvcDepthConfig uvc{};
  drv::v4l2::V4l2Io* uvc_io = nullptr;  //!< the UVC camera's system calls (null: the real ones; tests: emulated)
  drv::sim::SimConfig sim{};
  rt::PipelineParams pipeline{};  //!< its camera_to_display is replaced by `tof_to_display`
  // Calibration, in display coordinates (metres; origin at the display's centre, x right, y up, z towards
  // the hand behind the display; see firmware/config/CONFIG.md). The defaults are the simulated kiosk's.
  hal::Pose tof_to_display = drv::sim::kioskCameraToDisplay();  //!< ToF camera -> display
  rt::face::HeadCalibration webcam{};  //!< the webcam's intrinsics and pose (cam_to_display)
  float display_width_m = render::kDefaultPanelWidthM;   //!< the display's visible area
  float display_height_m = render::kDefaultPanelHeightM;
  //! The webcam and face tracker (kiosk): a V4L2 device; null: the scripted viewer (sim) or the default
  //! viewing position (kiosk without a webcam).
  const char* webcam_device = nullptr;
  drv::v4l2::V4l2Config webcam_v4l2{};
  drv::v4l2::V4l2Io* webcam_io = nullptr;  //!< the webcam's system calls (null: the real ones; tests: an emulated device)
  rt::face::FaceServiceParams face{};
  DisplayOutput display = DisplayOutput::None;
  render::KmsConfig kms{};
  const char* contact_sheet_path = nullptr;  //!< PNG grid of the frames at the snapshot interval
  render::ContactSheetConfig contact_sheet{};
  const char* record_path = nullptr;  //!< record every sensor frame (from the I/O side) to this file
  fw::rec::RecorderConfig recorder{};
  //! Keep the last seconds of sensor frames in memory and write them to this folder as a recording when a
  //! deadline is missed or tracking is lost (fw::rec::BlackBox).
  const char* blackbox_dir = nullptr;
  fw::rec::BlackBoxConfig blackbox{};
  // The renderer on its own thread (headless: Mesa surfaceless), viewed from the scripted viewer's eyes.
  // Rendering is on when a video or a snapshot folder is named.
  const char* video_path = nullptr;   //!< Y4M (4:2:0) of every rendered frame
  const char* snapshot_dir = nullptr; //!< PNG snapshots, one every snapshot_every frames
  uint32_t snapshot_every = 45;
  render::HeadlessConfig surface{};
  render::RenderConfig render{};
  drv::sim::SimViewerConfig viewer{};
  bool physics = true;            //!< the wall of dice (rt_pipeline/physics)
  rt::phys::PhysicsConfig physics_config{};
  bool paced = true;
  int64_t release_offset_ns = 2'000'000;  //!< paced: release this long after each frame's capture
  int rt_priority = 50;                   //!< SCHED_FIFO priority of the executive thread; 0: normal
  bool lock_memory = true;
  const char* log_path = "backreach-deadline.log";  //!< null: no deadline log
  const char* kiosk_serial = nullptr;     //!< the log's identity records; null: the system's serial
  uint64_t config_hash = 0;               //!< of the effective configuration, for the log's identity records
  bool journal = true;                    //!< aggregated summaries to the journal
  int64_t journal_interval_ns = 60'000'000'000;
  uint32_t sensor_fault_count = 0;
  SensorFault sensor_faults[kMaxSensorFaults]{};
  // Health supervision: systemd's notify socket is used when NOTIFY_SOCKET is set; the others when named.
  const char* watchdog_device = nullptr;  //!< e.g. /dev/watchdog
  uint32_t watchdog_timeout_s = rt::health::kDefaultHwWatchdogTimeoutS;
  const char* gpio_chip = nullptr;        //!< e.g. /dev/gpiochip0, for the heartbeat and LED lines
  uint32_t heartbeat_offset = 0;
  uint32_t led_offset = 1;
  uint32_t hang_count = 0;
  ThreadHang hangs[4]{};
  //! A standing notice (e.g. "configuration FILE does not load: running on the last good one") appended to
  //! every STATUS= the supervisor sends; render.notice shows it on the overlay. Must outlive the board.
  const char* status_notice = nullptr;
  //! Called on the executive's thread once it is set up, before the first frame (tests mark the thread).
  void (*on_rt_thread)(void* ctx) = nullptr;
  void* on_rt_thread_ctx = nullptr;
};

//! Stage slots of the board's table.
struct Slots {
  uint8_t acquire, detect, pixels, knn, outliers, cluster, hand_box, physics, publish, health;
};

//! The simulated camera's fault figures (sensor side) and what the frame path did about them.
struct SimCameraCounters {
  uint64_t disconnects = 0, reconnects = 0;  //!< unplug faults: camera gone / back (background relearned)
  uint64_t unplugged_frames = 0;             //!< sensor frames not delivered while unplugged
  uint64_t bad_frames = 0;                   //!< damaged frames handed over
  uint64_t rejected_frames = 0;              //!< frames the acquire stage refused (geometry, time, intrinsics)
  uint64_t face_lost_frames = 0;             //!< rendered frames whose eyes fell back because the face was lost
};

class SimBoard {
 public:
  SimBoard() = default;
  ~SimBoard();
  SimBoard(const SimBoard&) = delete;
  SimBoard& operator=(const SimBoard&) = delete;

  //! Builds every component and the stage table. InvalidArg (with `what`) for a bad configuration,
  //! IoError when the deadline log cannot be opened.
  fw::Status init(const SimBoardConfig& config, const char** what);
  //! Stalls a stage by name (see rt::exec::StageStall). InvalidArg for an unknown stage.
  fw::Status injectStall(const char* stage, uint64_t frame, int64_t duration_ns, uint32_t repeat, uint64_t every = 0);
  //! Runs `frames` executive frames (on an RT thread when permitted) and stops every thread. Returns once
  //! done; IoError when the recording could not be started or finished (recorderError() says why).
  fw::Status run(uint64_t frames);
  //! Asks a running run() to stop early (any thread, signal-safe).
  void requestStop() { stop_.store(true, std::memory_order_relaxed); }
  //! Frames done so far (any thread; progress display).
  uint64_t framesDone() const { return frames_done_.load(std::memory_order_relaxed); }
  uint64_t handFrames() const { return hand_frames_.load(std::memory_order_relaxed); }

  const rt::exec::Executive& executive() const { return *exec_; }
  const Slots& slots() const { return slots_; }
  const rt::exec::RealtimeOutcome& realtime() const { return rt_outcome_; }
  const fw::log::MissLogWriter* log() const { return log_.get(); }
  fw::LatestSlot<rt::SceneSnapshot>& scene() { return *scene_; }
  //! Sensor frames handed over, dropped and delayed by injected faults (I/O side).
  uint64_t sensorFrames() const { return sensor_frames_.load(std::memory_order_relaxed); }
  uint64_t sensorDropped() const { return sensor_dropped_.load(std::memory_order_relaxed); }
  const rt::health::Supervisor& supervisor() const { return *health_; }
  //! The USB camera's counters (zero on the simulated camera).
  drv::usbtof::CounterSnapshot usbCounters() const { return usb_cam_ ? usb_cam_->counters() : drv::usbtof::CounterSnapshot{}; }
  //! The UVC depth camera (null unless tof = Uvc): counters, chosen mode, infrared.
  const drv::uvc::UvcDepthCamera* uvcCamera() const { return uvc_cam_.get(); }
  SimCameraCounters cameraCounters() const {
    return {disconnects_.load(), reconnects_.load(), unplugged_frames_.load(), bad_frames_.load(), rejected_.load(),
            face_lost_.load()};
  }
  //! The webcam's and face thread's figures (zero without a webcam; read them after run()).
  bool hasWebcam() const { return webcam_ != nullptr; }
  hal::VideoCameraCounters webcamCounters() const { return webcam_ ? webcam_->counters() : hal::VideoCameraCounters{}; }
  rt::face::FaceServiceStats faceStats() const { return face_ ? face_->stats() : rt::face::FaceServiceStats{}; }
  uint64_t webcamOpenFailures() const { return webcam_open_failures_.load(); }
  //! The physics stage (null when configured off).
  const rt::phys::PhysicsStage* physics() const { return config_.physics ? physics_.get() : nullptr; }
  uint64_t physicsErrors() const { return physics_errors_; }
  //! The recorder's figures (zero when not recording); the error of its last failure.
  fw::rec::RecorderCounters recorderCounters() const { return recorder_ ? recorder_->counters() : fw::rec::RecorderCounters{}; }
  const char* recorderError() const { return record_error_.text; }
  //! The black box's figures (zero when off) and the path of its last dump ("" before the first).
  fw::rec::BlackBoxCounters blackBoxCounters() const { return bb_ ? bb_->counters() : fw::rec::BlackBoxCounters{}; }
  void lastBlackBoxDump(char* out, uint32_t cap) const {
    if (cap) out[0] = 0;
    if (bb_) bb_->lastDump(out, cap);
  }
  //! Rendering: frames rendered, their time (release of the scene -> GPU done), and the renderer's counters.
  //! Scenes the renderer has caught up with (rendered, or skipped as older than the one it rendered).
  uint64_t scenesCovered() const { return rendered_.load(std::memory_order_relaxed); }
  //! Frames rendered (a display takes the latest scene, so fewer than scenes published on a fast run).
  uint64_t framesRendered() const { return frames_drawn_.load(std::memory_order_relaxed); }
  const rt::exec::TimeHistogram& renderTime() const { return render_time_; }
  const render::RenderCounters* renderCounters() const { return renderer_ ? &renderer_->counters() : nullptr; }
  uint32_t snapshotsWritten() const { return snapshots_; }
  uint32_t contactSheetTiles() const { return sheet_ ? sheet_->tiles() : 0; }
  const char* renderError() const { return render_error_.text; }
  const rt::health::HealthReport& lastHealth() const { return last_health_; }
  //! Monotonic time the last hang fault was injected (0: none).
  int64_t hangInjectedAtNs() const { return hang_at_ns_; }
  //! A hash of every published hand box (bit-level), to compare runs.
  uint64_t resultHash() const { return hash_; }

 private:
  static void acquireStage(void* ctx, rt::exec::FrameContext& fc);
  static void detectStage(void* ctx, rt::exec::FrameContext& fc);
  static void publishStage(void* ctx, rt::exec::FrameContext& fc);
  static void healthStage(void* ctx, rt::exec::FrameContext& fc);
  static void physicsStage(void* ctx, rt::exec::FrameContext& fc);
  fw::Status initHealth(const char** what);
  static bool unpacedSource(void* ctx, uint64_t frame);
  void ioThread();
  void renderThread();
  void faceThread();
  //! Outputs that want every frame (unpaced runs wait for the renderer); a display only takes the latest.
  bool fileOutputs() const { return config_.video_path || config_.snapshot_dir || config_.contact_sheet_path; }
  bool rendering() const { return fileOutputs() || config_.display != DisplayOutput::None; }
  //! The acquire stage's check of a frame's header: the module's geometry, finite intrinsics, time moving on.
  bool acceptable(const hal::TofFrame& f);
  //! Damages frame i (a kBad fault) in one of four ways, by its place in the fault.
  void damage(hal::TofFrame& f, uint64_t i, uint64_t first);
  //! Renders sensor frame i into the slot's back buffer; false when a fault drops it.
  bool produce(uint64_t i, int64_t t_capture_ns);
  const SensorFault* faultFor(uint64_t i, SensorFault::Kind k) const;

  SimBoardConfig config_{};
  char what_buf_[320] = {};  // init()'s message when it names a path and errno
  drv::PosixClock clock_;
  drv::ManualClock sim_clock_;
  std::unique_ptr<drv::sim::SimTofCamera> camera_;
  std::unique_ptr<fw::LatestSlot<hal::TofFrame>> tof_slot_;
  std::unique_ptr<drv::usbtof::UsbTofCamera> usb_cam_;
  std::unique_ptr<hal::TofFrame> usb_frame_;  // the kiosk camera's (USB or UVC) frame this period
  std::unique_ptr<drv::v4l2::SystemIo> uvc_sys_io_;
  std::unique_ptr<drv::uvc::UvcDepthCamera> uvc_cam_;
  hal::TofCamera* kiosk_cam_ = nullptr;  // usb_cam_ or uvc_cam_
  const hal::TofFrame* current_ = nullptr;  // the frame this period's stages work on
  std::unique_ptr<rt::Pipeline> pipeline_;
  std::unique_ptr<rt::phys::PhysicsStage> physics_;
  std::unique_ptr<fw::rec::Recorder> recorder_;
  std::unique_ptr<fw::rec::BlackBox> bb_;
  uint64_t bb_misses_seen_ = 0;
  rt::TrackState bb_last_state_ = rt::TrackState::NoHand;
  int64_t last_capture_ns_ = 0;
  std::atomic<bool> unplugged_{false}, relearn_{false};
  std::atomic<uint64_t> disconnects_{0}, reconnects_{0}, unplugged_frames_{0}, bad_frames_{0}, rejected_{0}, face_lost_{0};
  int64_t last_accepted_capture_ns_ = INT64_MIN;
  std::unique_ptr<drv::v4l2::SystemIo> v4l2_io_;
  std::unique_ptr<drv::v4l2::V4l2Camera> webcam_;
  std::unique_ptr<rt::face::FaceService> face_;
  std::thread face_thread_;
  std::atomic<bool> face_running_{false};
  std::atomic<uint64_t> webcam_open_failures_{0};
  rt::health::ThreadId hb_cam_ = 0xff;
  std::unique_ptr<render::HeadlessSurface> surface_;
  std::unique_ptr<render::KmsSurface> kms_;
  std::unique_ptr<render::ContactSheet> sheet_;
  std::unique_ptr<render::Renderer> renderer_;
  render::Y4mWriter y4m_;
  render::Error render_error_{};
  drv::sim::SimViewer viewer_{};
  fw::LatestSlot<rt::EyePositions> eyes_;
  std::atomic<uint64_t> rendered_{0}, published_{0}, frames_drawn_{0};
  std::atomic<bool> abort_run_{false};
  std::atomic<bool> render_running_{false}, render_ready_{false}, render_failed_{false};
  rt::exec::TimeHistogram render_time_;
  uint32_t snapshots_ = 0;
  uint64_t next_snapshot_frame_ = 0;
  rt::health::ThreadId hb_render_ = 0xff;
  fw::io::IoError record_error_{};
  uint64_t physics_errors_ = 0;
  std::unique_ptr<rt::exec::Executive> exec_;
  std::unique_ptr<fw::LatestSlot<rt::SceneSnapshot>> scene_;
  std::unique_ptr<fw::log::MissLogWriter> log_;
  fw::log::JournalSummarySink journal_;
  std::unique_ptr<rt::health::Supervisor> health_;
  drv::lnx::SystemdNotifier notifier_;
  drv::lnx::LinuxWatchdog watchdog_;
  drv::lnx::GpiodLine heartbeat_line_, led_line_;
  rt::health::ThreadId hb_exec_ = 0, hb_io_ = 0, hb_logger_ = 0;
  rt::health::HealthReport last_health_{};
  int64_t hang_at_ns_ = 0;
  Slots slots_{};
  rt::exec::RealtimeOutcome rt_outcome_{};
  rt::FrameResult result_{};
  uint32_t last_seq_ = 0xffffffffu;
  bool have_result_ = false;
  int64_t t0_ns_ = 0;
  int64_t delivered_ns_ = 0;  // unpaced: when the frame source handed the current frame over
  uint64_t hash_ = 0xcbf29ce484222325ull;
  std::atomic<bool> stop_{false};
  std::atomic<bool> io_running_{false};
  std::atomic<uint64_t> frames_done_{0}, hand_frames_{0};
  std::atomic<uint64_t> kicks_withheld_{0};  //!< the supervisor's count, mirrored for the logger thread
  std::atomic<uint64_t> sensor_frames_{0}, sensor_dropped_{0};
};

}  // namespace board
