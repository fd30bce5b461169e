// The kiosk application: the firmware's frame path, threads and supervision, written against the HAL only.
// A board (firmware/boards) owns the drivers and hands the application a plain struct of HAL references
// (app::Hal); `backreach run` builds a board, then runs this application on it.
//
//   camera (poll) --> RT executive: acquire -> detect (pixels, knn, outliers, cluster, hand_box) -> physics
//   -> publish scene --(LatestSlot<SceneSnapshot>)--> render thread (Renderer on the board's Display);
//   webcam --> face thread --(LatestSlot<EyePositions>)--> render thread;
//   deadline-miss records --(SpscRing)--> logger thread -> deadline log file, journal summaries;
//   health stage -> supervisor -> service manager, hardware watchdog, heartbeat line, status LED.
//
// Paced, the camera hands frames over at its own rate and the executive's releases sit `release_offset`
// after each capture. Unpaced (as fast as possible), the executive's frame source triggers frame k of the
// camera (hal::TofTrigger) before frame k is released, so both modes see the same frames.
//
// The renderer's status is never dropped: render and present failures are counted, and a display that fails
// every frame makes the health state unhealthy. Threads are started from a table in order and stopped in
// reverse; every wait is bounded.
//
// Memory: the application is large (frames, pipeline, histograms): create it once with std::make_unique.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

#include "firmware/base/error_text.hpp"
#include "firmware/base/latest_slot.hpp"
#include "firmware/base/status.hpp"
#include "firmware/log/miss_log_writer.hpp"
#include "firmware/record/black_box.hpp"
#include "firmware/record/recorder.hpp"
#include "firmware/record/replay.hpp"
#include "hal/clock.hpp"
#include "hal/geometry.hpp"
#include "hal/gpio.hpp"
#include "hal/service_manager.hpp"
#include "hal/tof_camera.hpp"
#include "hal/tof_frame.hpp"
#include "hal/tof_trigger.hpp"
#include "hal/video_camera.hpp"
#include "hal/watchdog.hpp"
#include "firmware/config/capacities.hpp"
#include "firmware/config/kiosk_defaults.hpp"
#include "render/contact_sheet.hpp"
#include "render/projection.hpp"
#include "render/renderer.hpp"
#include "render/surface.hpp"
#include "render/y4m_writer.hpp"
#include "rt_pipeline/exec/executive.hpp"
#include "rt_pipeline/exec/rt_thread.hpp"
#include "rt_pipeline/face/face_service.hpp"
#include "rt_pipeline/health/supervisor.hpp"
#include "rt_pipeline/physics/physics_stage.hpp"
#include "rt_pipeline/pipeline.hpp"
#include "rt_pipeline/result_hash.hpp"
#include "rt_pipeline/point_budget.hpp"
#include "rt_pipeline/scene.hpp"

namespace app {

//! A thread whose heartbeat stops at an executive frame (a hang, as the supervisor sees it).
struct ThreadHang {
  char thread[16] = {};  //!< executive, tof_io, logger
  uint64_t frame = 0;
};

//! Executive frames `first`.. `first + count - 1`, again every `every` frames (0: once).
struct FrameWindow {
  uint64_t first = 0;
  uint32_t count = 0;
  uint64_t every = 0;
  bool covers(uint64_t f) const {
    if (count == 0 || f < first) return false;
    return every ? (f - first) % every < count : f < first + count;
  }
};
inline constexpr uint32_t kMaxFaceLost = cfg::kMaxFaceLostFaults;

//! Where the rendered frames go. None: no renderer unless a video or snapshots are asked for.
enum class DisplayOutput : uint8_t { None, Headless, Kms };

//! The render surface, opened by the board's display on the render thread (an OpenGL ES context is bound
//! to the thread that opens it). The application draws with render::Renderer and presents through it.
class Display {
 public:
  virtual ~Display() = default;
  //! Opens the surface and makes its context current on the calling thread.
  virtual fw::Status open(fw::ErrorText* err) = 0;
  //! The open surface (valid between open() and close()).
  virtual render::Surface& surface() = 0;
  virtual void close() = 0;
};

//! What a board hands the application: its drivers, as the HAL sees them. Optional parts are null.
struct Hal {
  hal::Clock& clock;
  hal::TofCamera& tof;
  //! The ToF frame's mode (the application reserves its frames and pipeline for it).
  uint16_t tof_width = 0, tof_height = 0;
  //! Unpaced runs trigger the camera's frames (null: the camera runs paced only).
  hal::TofTrigger* tof_trigger = nullptr;
  //! Installs the supervisor's tof_io heartbeat on the camera's I/O thread (null: none).
  void (*set_tof_heartbeat)(void* board, void (*beat)(void* ctx), void* ctx) = nullptr;
  //! The camera link's disconnects and reconnects (any thread; atomics only; null: none).
  void (*tof_link)(void* board, uint64_t* lost, uint64_t* back) = nullptr;
  //! A paced camera's first capture time, once its stream started (0: unknown; the executive then starts
  //! on its own clock).
  int64_t (*first_capture_ns)(void* board) = nullptr;
  void* board = nullptr;
  hal::VideoCamera* webcam = nullptr;       //!< the face tracker's camera
  hal::ServiceManager* service = nullptr;   //!< systemd (null when not started by one)
  hal::Watchdog* watchdog = nullptr;        //!< opened hardware watchdog
  hal::GpioLine* heartbeat_line = nullptr;  //!< external watchdog's input
  hal::GpioLine* status_led = nullptr;
  //! The viewer's eyes when there is no webcam (the simulated board's scripted viewer; null: the default
  //! viewing position).
  rt::EyePositions (*scripted_eyes)(void* board, int64_t t_ns) = nullptr;
  Display* display = nullptr;     //!< where rendered frames go (null: no rendering)
  bool display_readback = false;  //!< the display can read frames back (videos, snapshots)
};

//! The black box's memory cap by default (AppConfig::blackbox_memory_mb, log.blackbox_memory_mb).
inline constexpr uint32_t kDefaultBlackBoxMemoryMb = 256;
inline constexpr uint64_t kDefaultBlackBoxMemoryBytes = uint64_t{kDefaultBlackBoxMemoryMb} << 20;

struct AppConfig {
  rt::PipelineParams pipeline{};  //!< its camera_to_display is replaced by `tof_to_display`
  //! The detection's threads (pipeline.workers; replaces pipeline.workers at init): 1..8, or 0 for the
  //! board's cores less cfg::kCoresForIoAndRender (at least 1).
  uint32_t workers = 0;
  // Calibration, in display coordinates (metres; origin at the display's centre, x right, y up, z towards
  // the hand behind the display; see firmware/config/CONFIG.md). The defaults are the kiosk's.
  hal::Pose tof_to_display = cfg::defaultCameraToDisplay();  //!< ToF camera -> display
  float table_y = cfg::kDefaultTableY;                       //!< the table top's height (display y)
  rt::face::HeadCalibration webcam{};                        //!< the webcam's intrinsics and pose (cam_to_display)
  float display_width_m = render::kDefaultPanelWidthM;       //!< the display's visible area
  float display_height_m = render::kDefaultPanelHeightM;
  rt::face::FaceServiceParams face{};
  DisplayOutput display = DisplayOutput::None;
  const char* contact_sheet_path = nullptr;  //!< PNG grid of the frames at the snapshot interval
  render::ContactSheetConfig contact_sheet{};
  const char* record_path = nullptr;  //!< record every sensor frame to this file
  fw::rec::RecorderConfig recorder{};
  //! Keep the last seconds of sensor frames in memory and write them to this folder as a recording when a
  //! deadline is missed or tracking is lost (fw::rec::BlackBox).
  const char* blackbox_dir = nullptr;
  fw::rec::BlackBoxConfig blackbox{};  //!< its history_bytes and prefix_bytes are set from the mode (planBlackBox)
  //! The black box's memory cap in MiB (history and prefix together); see planBlackBox().
  uint32_t blackbox_memory_mb = kDefaultBlackBoxMemoryMb;
  // The renderer on its own thread, viewed from the tracked (or scripted) viewer's eyes. Rendering is on
  // when a display, a video or a snapshot folder is named.
  const char* video_path = nullptr;    //!< Y4M (4:2:0) of every rendered frame
  const char* snapshot_dir = nullptr;  //!< PNG snapshots, one every snapshot_every frames
  uint32_t snapshot_every = 45;
  render::RenderConfig render{};
  bool physics = true;  //!< the wall of dice (rt_pipeline/physics)
  rt::phys::PhysicsConfig physics_config{};
  bool paced = true;
  int64_t release_offset_ns = 2'000'000;  //!< paced: release this long after each frame's capture
  int rt_priority = 50;                   //!< SCHED_FIFO priority of the executive thread; 0: normal
  bool lock_memory = true;
  const char* log_path = "backreach-deadline.log";  //!< null: no deadline log
  const char* kiosk_serial = nullptr;               //!< the log's identity records; null: the system's serial
  uint64_t config_hash = 0;                         //!< of the effective configuration, for the log's identity records
  bool journal = true;                              //!< aggregated summaries to the journal
  int64_t journal_interval_ns = 60'000'000'000;
  //! Start-up's bounded waits (executive.start_timeout_s): the renderer's EGL set-up and first frame (its
  //! shaders compile then: minutes on an emulated CPU), the executive's first frame.
  int64_t start_timeout_ns = 120'000'000'000;
  uint32_t watchdog_timeout_s = rt::health::kDefaultHwWatchdogTimeoutS;
  //! The executive thread's fatal heartbeat threshold (health.executive_fatal_ms): a frame slower than this
  //! is taken for a hang, and the fault latches (kicks withheld). Emulated CPUs need more than the default.
  uint32_t executive_fatal_ms = static_cast<uint32_t>(rt::health::kExecutiveThread.fatal_ns / rt::health::kMs);
  //! Every supervised thread's fatal threshold is at least this (health.min_fatal_ms; 0: each its own). An
  //! emulated or much slower CPU starves the sensor I/O and render threads as well as the executive.
  uint32_t min_fatal_ms = 0;
  //! The adaptive point budget (rt::PointBudget): its max_points and stage budget are set at init from
  //! pipeline.point_budget and the detection's stage budgets.
  //! Off by default (pipeline.adaptive_budget): the results then depend on the input alone, not on the
  //! machine's speed, so a run equals the replay of its recording on any machine and under emulation.
  rt::PointBudgetParams point_budget{};
  //! Fault injection: the detection's work multiplied by this (>= 1; it spins for the extra time).
  float detect_slowdown = 1.0f;
  uint32_t hang_count = 0;
  ThreadHang hangs[4]{};
  //! The viewer's face lost for these executive frames (the renderer's eyes fall back to the default).
  uint32_t face_lost_count = 0;
  FrameWindow face_lost[kMaxFaceLost]{};
  //! A standing notice (e.g. "configuration FILE does not load: running on the last good one") appended to
  //! every STATUS= the supervisor sends; render.notice shows it on the overlay. Must outlive the app.
  const char* status_notice = nullptr;
  //! Called on the executive's thread once it is set up, before the first frame (tests mark the thread).
  void (*on_rt_thread)(void* ctx) = nullptr;
  void* on_rt_thread_ctx = nullptr;
  //! Called on the executive's thread with each frame's detection result (tests compare runs; must not
  //! allocate or block).
  void (*on_result)(void* ctx, uint64_t frame, const rt::FrameResult& r) = nullptr;
  void* on_result_ctx = nullptr;
};

//! Stage slots of the application's table.
struct Slots {
  uint8_t acquire, detect, pixels, knn, outliers, cluster, hand_box, physics, publish, health;
};

//! What the frame path did with the camera's frames.
//! The black box's memory for one camera mode, as run() reserves it at start-up.
struct BlackBoxPlan {
  uint64_t history_bytes = 0;  //!< the history ring
  uint64_t prefix_bytes = 0;   //!< the background-learning frames
  uint64_t frame_bytes = 0;    //!< one frame stored raw (the codec's worst case)
  float seconds = 0;           //!< history guaranteed even when every frame is stored raw
  bool capped = false;         //!< the memory cap made the history shorter than asked (or the prefix smaller)
};
//! Sizes the black box from the camera's mode: the history holds `c.seconds` of frames at `period_ns`
//! plus `c.post_frames` (and one frame of slack for the ring's wrap), the prefix `c.prefix_frames`, each
//! frame at its raw size (what the codec stores when compression does not help), so the seconds hold
//! whatever the scene. Within `cap_bytes`: when both do not fit, both shrink in proportion (the history
//! never below two frames) and `seconds` says what is kept.
//! `depth_counts`: the camera records its native planes (hal::TofDeviceInfo::depth_counts), so a frame needs
//! fw::rec::nativePayloadBytesFor() at most instead of payloadBytesFor().
BlackBoxPlan planBlackBox(const fw::rec::BlackBoxConfig& c, uint32_t pixels, int64_t period_ns, uint64_t cap_bytes,
                          bool depth_counts = false);

struct FramePathCounters {
  uint64_t rejected_frames = 0;   //!< frames the acquire stage refused (geometry, time, intrinsics)
  uint64_t face_lost_frames = 0;  //!< rendered frames whose eyes fell back because the face was lost
  uint64_t camera_gone = 0;       //!< polls that found the camera disconnected
  uint64_t relearns = 0;          //!< background relearnt after the camera came back
};

//! The renderer's and display's failures, counted per step (never dropped).
struct RenderFaults {
  uint64_t render_failures = 0;    //!< Renderer::render failed (GL errors, the display's present failed)
  uint64_t render_timeouts = 0;    //!< Renderer::render ran out of a bounded wait (GPU or display late)
  uint64_t readback_failures = 0;  //!< frames that could not be read back for the video or snapshots
  uint64_t video_failures = 0;     //!< video frames not written
  uint64_t snapshot_failures = 0;  //!< snapshots not written
  uint64_t consecutive_render_failures = 0;
};

class KioskApp {
 public:
  explicit KioskApp(const Hal& hal) : hal_(hal), clock_(hal.clock) {}
  ~KioskApp();
  KioskApp(const KioskApp&) = delete;
  KioskApp& operator=(const KioskApp&) = delete;

  //! Builds every component and the stage table. InvalidArg (with `what`) for a bad configuration,
  //! IoError when the deadline log cannot be opened.
  fw::Status init(const AppConfig& config, fw::ErrorText* what);
  //! Stalls a stage by name (see rt::exec::StageStall). InvalidArg for an unknown stage.
  fw::Status injectStall(const char* stage, uint64_t frame, int64_t duration_ns, uint32_t repeat, uint64_t every = 0);
  //! Runs `frames` executive frames (on an RT thread when permitted) and stops every thread. Returns once
  //! done; IoError when a thread or the recording could not be started or finished (errors say why).
  fw::Status run(uint64_t frames);
  //! Asks a running run() to stop early (any thread, signal-safe).
  void requestStop() { stop_.store(true, std::memory_order_relaxed); }
  uint64_t framesDone() const { return frames_done_.load(std::memory_order_relaxed); }
  uint64_t handFrames() const { return hand_frames_.load(std::memory_order_relaxed); }

  const rt::exec::Executive& executive() const { return *exec_; }
  const Slots& slots() const { return slots_; }
  const rt::exec::RealtimeOutcome& realtime() const { return rt_outcome_; }
  const fw::log::MissLogWriter* log() const { return log_.get(); }
  fw::LatestSlot<rt::SceneSnapshot>& scene() { return *scene_; }
  const rt::health::Supervisor& supervisor() const { return *health_; }
  FramePathCounters framePathCounters() const {
    return {rejected_.load(), face_lost_.load(), camera_gone_polls_.load(), relearns_.load()};
  }
  bool hasWebcam() const { return hal_.webcam != nullptr; }
  rt::face::FaceServiceStats faceStats() const { return face_ ? face_->stats() : rt::face::FaceServiceStats{}; }
  uint64_t webcamOpenFailures() const { return webcam_open_failures_.load(); }
  const rt::phys::PhysicsStage* physics() const { return config_.physics ? physics_.get() : nullptr; }
  uint64_t physicsErrors() const { return physics_errors_; }
  fw::rec::RecorderCounters recorderCounters() const {
    return recorder_ ? recorder_->counters() : fw::rec::RecorderCounters{};
  }
  const char* recorderError() const { return record_error_.text; }
  fw::rec::BlackBoxCounters blackBoxCounters() const { return bb_ ? bb_->counters() : fw::rec::BlackBoxCounters{}; }
  //! The black box's memory as run() reserved it for the camera's mode (zero without a black box).
  const BlackBoxPlan& blackBoxPlan() const { return bb_plan_; }
  void lastBlackBoxDump(char* out, uint32_t cap) const {
    if (cap) out[0] = 0;
    if (bb_) bb_->lastDump(out, cap);
  }
  //! Scenes the renderer has caught up with (rendered, or skipped as older than the one it rendered).
  uint64_t scenesCovered() const { return rendered_.load(std::memory_order_relaxed); }
  //! Frames rendered successfully (a display takes the latest scene, so fewer than scenes published).
  uint64_t framesRendered() const { return frames_drawn_.load(std::memory_order_relaxed); }
  const rt::exec::TimeHistogram& renderTime() const { return render_time_; }
  const render::RenderCounters* renderCounters() const { return renderer_ ? &renderer_->counters() : nullptr; }
  RenderFaults renderFaults() const;
  uint32_t snapshotsWritten() const { return snapshots_; }
  uint32_t contactSheetTiles() const { return sheet_ ? sheet_->tiles() : 0; }
  const char* renderError() const { return render_error_.text; }
  const rt::health::HealthReport& lastHealth() const { return last_health_; }
  int64_t hangInjectedAtNs() const { return hang_at_ns_; }
  //! rt::ResultHash over every frame the pipeline processed (the figure a replay of the run's recording prints).
  uint64_t resultHash() const { return hash_.value(); }
  uint32_t resultFrames() const { return hash_.frames(); }  //!< the frames resultHash() covers
  //! The adaptive point budget (its value now, lowest, changes).
  const rt::PointBudget& pointBudget() const { return budget_; }

 private:
  static fw::Status acquireStage(void* ctx, rt::exec::FrameContext& fc);
  static fw::Status detectStage(void* ctx, rt::exec::FrameContext& fc);
  static fw::Status publishStage(void* ctx, rt::exec::FrameContext& fc);
  static fw::Status healthStage(void* ctx, rt::exec::FrameContext& fc);
  static fw::Status physicsStage(void* ctx, rt::exec::FrameContext& fc);
  fw::Status initHealth(fw::ErrorText* what);
  static bool unpacedSource(void* ctx, uint64_t frame);
  void renderThread();
  void faceThread();
  bool fileOutputs() const { return config_.video_path || config_.snapshot_dir || config_.contact_sheet_path; }
  bool rendering() const {
    return hal_.display != nullptr && (fileOutputs() || config_.display != DisplayOutput::None);
  }
  bool faceLost(uint64_t frame) const;
  //! The acquire stage's check of a frame's header: the camera's geometry, finite intrinsics, time moving on.
  bool acceptable(const hal::TofFrame& f);
  //! The run's threads, started in table order and stopped in reverse (kThreads).
  struct ThreadEntry {
    const char* name;
    bool (*wanted)(KioskApp* a);
    fw::Status (*start)(KioskApp* a);
    void (*stop)(KioskApp* a);
  };
  static constexpr uint32_t kThreadCount = 4;
  static const ThreadEntry kThreads[kThreadCount];
  fw::Status startThreads(uint32_t* started);
  void stopThreads(uint32_t started);
  static fw::Status startExec(KioskApp* a);
  static void stopExec(KioskApp* a);
  static fw::Status startRender(KioskApp* a);
  static void stopRender(KioskApp* a);
  static fw::Status startFace(KioskApp* a);
  static void stopFace(KioskApp* a);
  static fw::Status startTof(KioskApp* a);
  static void stopTof(KioskApp* a);
  static bool wantAlways(KioskApp* a);
  static bool wantRender(KioskApp* a);
  static bool wantFace(KioskApp* a);

  Hal hal_;
  hal::Clock& clock_;
  AppConfig config_{};
  std::unique_ptr<hal::TofFrame> frame_;  // the camera's frame this period
  const hal::TofFrame* current_ = nullptr;
  bool camera_gone_ = false;
  std::unique_ptr<rt::Pipeline> pipeline_;
  rt::PointBudget budget_;
  std::unique_ptr<rt::phys::PhysicsStage> physics_;
  std::unique_ptr<fw::rec::Recorder> recorder_;
  std::unique_ptr<fw::rec::BlackBox> bb_;
  BlackBoxPlan bb_plan_{};
  uint64_t bb_misses_seen_ = 0;
  rt::TrackState bb_last_state_ = rt::TrackState::NoHand;
  int64_t last_capture_ns_ = 0;
  std::atomic<uint64_t> rejected_{0}, face_lost_{0}, camera_gone_polls_{0}, relearns_{0};
  int64_t last_accepted_capture_ns_ = INT64_MIN;
  std::unique_ptr<rt::face::FaceService> face_;
  std::thread face_thread_;
  std::atomic<bool> face_running_{false};
  std::atomic<uint64_t> webcam_open_failures_{0};
  rt::health::ThreadId hb_cam_ = 0xff;
  std::unique_ptr<render::ContactSheet> sheet_;
  std::unique_ptr<render::Renderer> renderer_;
  render::Y4mWriter y4m_;
  fw::ErrorText render_error_{};
  fw::LatestSlot<rt::EyePositions> eyes_;
  std::atomic<uint64_t> rendered_{0}, published_{0}, frames_drawn_{0};
  std::atomic<uint64_t> render_failures_{0}, render_timeouts_{0}, readback_failures_{0}, video_failures_{0},
      snapshot_failures_{0}, consecutive_render_failures_{0};
  std::atomic<bool> render_running_{false}, render_ready_{false}, render_failed_{false};
  rt::exec::TimeHistogram render_time_;
  uint32_t snapshots_ = 0;
  uint64_t next_snapshot_frame_ = 0;
  rt::health::ThreadId hb_render_ = 0xff;
  fw::ErrorText record_error_{};
  uint64_t physics_errors_ = 0;
  std::unique_ptr<rt::exec::Executive> exec_;
  std::unique_ptr<fw::LatestSlot<rt::SceneSnapshot>> scene_;
  std::unique_ptr<fw::log::MissLogWriter> log_;
  fw::log::JournalSummarySink journal_;
  std::unique_ptr<rt::health::Supervisor> health_;
  rt::health::ThreadId hb_exec_ = 0, hb_io_ = 0, hb_logger_ = 0;
  std::array<rt::health::ThreadId, rt::WorkerPool::kMaxWorkers> hb_workers_{};  //!< [1..workers)
  rt::health::HealthReport last_health_{};
  int64_t hang_at_ns_ = 0;
  Slots slots_{};
  rt::exec::RealtimeOutcome rt_outcome_{};
  rt::FrameResult result_{};
  uint32_t last_seq_ = 0xffffffffu;
  bool have_result_ = false;
  int64_t delivered_ns_ = 0;  // unpaced: when the frame source handed the current frame over
  rt::ResultHash hash_;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> frames_done_{0}, hand_frames_{0};
  std::atomic<uint64_t> kicks_withheld_{0};
  // run()'s executive thread hand-shake: 0 setting up, 1 ready, 2 go, 3 done.
  std::atomic<int> phase_{0};
  std::atomic<bool> abort_run_{false};
  int64_t first_release_ = -1;
  uint64_t run_frames_ = 0;
  std::thread rt_thread_, render_thread_;
};

}  // namespace app
