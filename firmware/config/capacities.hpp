// Every capacity and budget of the firmware in one place, so that a review can check them: how much the
// frame loop's buffers hold (reserved at start-up or fixed in the objects), how many of a thing an area
// keeps, and how long each stage of the 45 ms frame may take. An area may give a number a local name
// (rt::phys::kMaxSlabs = cfg::kMaxPhysicsSlabs), never a second value.
//
// What stays beside its code, and why:
//  - an area's thresholds and defaults (the health supervisor's warn/fatal times, health_config.hpp; the
//    physics' ranges, physics_config.hpp): settings a configuration file may change, not capacities;
//  - limits that follow from an algorithm's encoding or are derived from the numbers here (the voxel
//    grid's 10 bits per axis of its Morton key and its level count, voxel_knn.hpp; the outlier filter's
//    sorting-network size; a V4L2 buffer's bytes from the webcam frame's size; the worker pool's context
//    bytes and its most workers; the rejected clusters a frame result names): changing them here would not
//    change the code that they describe;
//  - what an input file may hold (PCD, images, the configuration and its TOML syntax: firmware/io,
//    firmware/config), checked while it is read: they bound a parser's work, no frame-loop buffer;
//  - a maintainer tool's argument ranges and tables (contact sheet, headless surface and Y4M sides,
//    render/; the log report's bins and events, firmware/log; calibrate's and the CLI's frame counts and
//    notes, firmware/cli, firmware/record): checked when the tool starts or sized for its one run;
//  - the installer's calibration (its targets, webcam stations and fingertip window, firmware/calib): the
//    procedure's own sizes, run before the frame loop starts;
//  - a device's protocol and driver limits (USB ToF, Kinect v2, the UVC depth camera's buffers and sysfs
//    nodes, libusb's hotplug product ids, sd_notify's status line: drivers/*/): the device's or the
//    system interface's, not the firmware's.
#pragma once

#include <cstdint>

namespace cfg {

// ---- ToF camera -------------------------------------------------------------------------------
//! The simulated camera's mode and the USB ToF module's default (pmd CamBoard class). Frames are
//! reserved at start-up from the camera's own mode (hal::TofFrame::reserve), not from these.
inline constexpr uint16_t kTofWidth = 200;
inline constexpr uint16_t kTofHeight = 200;
inline constexpr uint32_t kTofPixels = uint32_t{kTofWidth} * kTofHeight;
//! Ceiling of a camera's mode: the largest frame any buffer is reserved for (1280x720, the largest
//! depth mode of the UVC depth cameras the kiosk supports).
inline constexpr uint32_t kMaxFramePixels = 1280u * 720u;
inline constexpr int64_t kFramePeriodNs = 45'000'000;  //!< one ToF frame every 45 ms

// ---- Pipeline ---------------------------------------------------------------------------------
// The pixel stage and the neighbour search reserve their buffers at start-up from the camera's mode
// (rt::Pipeline::reserveFor), up to kMaxFramePixels; these bound the parameters.
//! Largest adaptive point budget (and cluster/hand point parameters): the cloud the neighbour search
//! gets within its stage budget at k = 30.
inline constexpr uint32_t kMaxPointBudget = 40'000;
//! Cores the detection's worker pool leaves to the other busy threads by default (pipeline.workers = 0):
//! the ToF camera's I/O thread and the renderer.
inline constexpr uint32_t kCoresForIoAndRender = 2;
//! Largest k for the neighbour search.
inline constexpr uint32_t kMaxK = 64;
//! Neighbour-list entries reserved per point: k up to this for every reserved point (a larger k is
//! reserved for when the parameters ask for it).
inline constexpr uint32_t kNeighbourEntriesPerPoint = 32;
//! Voxel grid: most cells a frame's bounding box may span (the cell size grows to respect it).
inline constexpr uint32_t kMaxVoxelCells = 1u << 20;
//! Most clusters reported per frame (the rest are counted, not described).
inline constexpr uint32_t kMaxClusters = 64;
//! Frames accumulated to learn the static background (the paper: 50).
inline constexpr uint32_t kDefaultBackgroundFrames = 50;

// ---- Stage budgets (microseconds); their sum leaves explicit slack under the 45 ms period -------
inline constexpr uint32_t kBudgetPixelUs = 1'500;  //!< amplitude + background + down-sample + cloud
inline constexpr uint32_t kBudgetKnnUs = 12'000;   //!< voxel grid build + exact kNN
inline constexpr uint32_t kBudgetOutlierUs = 3'000;
inline constexpr uint32_t kBudgetClusterUs = 2'000;
inline constexpr uint32_t kBudgetHandBoxUs = 500;  //!< PCA box, spheres, tracker
inline constexpr uint32_t kBudgetDetectionUs =
    kBudgetPixelUs + kBudgetKnnUs + kBudgetOutlierUs + kBudgetClusterUs + kBudgetHandBoxUs;
static_assert(kBudgetDetectionUs <= 20'000, "detection must leave the physics, render hand-off and health stages room");

// ---- The executive's frame: the stage table run every 45 ms -------------------------------------
inline constexpr uint32_t kBudgetAcquireUs = 500;      //!< take the latest ToF frame from the I/O thread's slot
inline constexpr uint32_t kBudgetDetectOtherUs = 300;  //!< the pipeline's work outside its timed stages
inline constexpr uint32_t kBudgetPhysicsUs =
    4'000;  //!< Box2D step of every slab (0.9 ms CPU on x86 with the hand in the wall)
inline constexpr uint32_t kBudgetPublishUs = 500;  //!< scene snapshot to the renderer
inline constexpr uint32_t kBudgetHealthUs = 200;   //!< heartbeat check and watchdog kicks
inline constexpr uint32_t kBudgetFrameUs = kBudgetAcquireUs + kBudgetDetectionUs + kBudgetDetectOtherUs +
                                           kBudgetPhysicsUs + kBudgetPublishUs + kBudgetHealthUs;
//! What the stage budgets leave free in every period: wake-up latency, preemption, a slow frame.
inline constexpr uint32_t kFrameSlackUs = static_cast<uint32_t>(kFramePeriodNs / 1000) - kBudgetFrameUs;
static_assert(kBudgetFrameUs + 10'000 <= kFramePeriodNs / 1000, "the stage budgets must leave at least 10 ms of slack");
//! Most stages in the executive's table (and in a deadline-miss record).
inline constexpr uint32_t kMaxExecStages = 14;

// ---- Scene handed to the renderer (rt::SceneSnapshot) ------------------------------------------
inline constexpr uint32_t kMaxDice = 256;          //!< over all physics slabs
inline constexpr uint32_t kMaxHandCircles = 8;     //!< hand-sphere cross-sections over all slabs
inline constexpr uint32_t kMaxScenePoints = 4096;  //!< filtered points kept for the debug view

// ---- Physics (rt::phys) -------------------------------------------------------------------------
//! Most slabs (Box2D worlds); two hand circles each must fit kMaxHandCircles.
inline constexpr uint32_t kMaxPhysicsSlabs = 4;
//! Static storage for Box2D's own allocations (block-allocator chunks, broad-phase trees, solver scratch
//! above its 100 KiB stack); the usable part is PhysicsConfig::arena_bytes. kPhysicsArenaReserveBytes more
//! serve the step that runs past that limit, so that it completes before the stage resets the scene.
inline constexpr uint32_t kPhysicsArenaBytes = 2u << 20;
inline constexpr uint32_t kPhysicsArenaReserveBytes = 512u << 10;

// ---- Health supervisor (rt::health) -------------------------------------------------------------
//! Most supervised threads (the five named threads and up to seven pool workers), and the most hardware
//! watchdogs one supervisor kicks.
inline constexpr uint32_t kMaxSupervisedThreads = 12;
inline constexpr uint32_t kMaxWatchdogs = 2;

// ---- Webcam and face detection (hal::VideoFrame, drv::v4l2, rt::face) ---------------------------
inline constexpr uint32_t kMaxVideoWidth = 640;  //!< a webcam frame's luma plane (hal::VideoFrame)
inline constexpr uint32_t kMaxVideoHeight = 480;
inline constexpr uint32_t kMaxV4l2Buffers = 4;         //!< device buffers the V4L2 webcam driver maps
inline constexpr uint32_t kMaxV4l2Modes = 4;           //!< modes the driver tries in order
inline constexpr uint32_t kMaxV4l2ListedModes = 64;    //!< (format, size) entries kept of what a capture node lists
inline constexpr uint32_t kMaxFaceImageWidth = 640;    //!< largest image the face detector accepts (webcam 640x480)
inline constexpr uint32_t kMaxFaceImageHeight = 640;   //!< portrait photos up to 640x640 too
inline constexpr uint32_t kMaxFaceRawHits = 2048;      //!< windows accepted by the cascade, per call
inline constexpr uint32_t kMaxFaces = 32;              //!< grouped faces returned
inline constexpr uint32_t kMaxFaceClusters = 256;      //!< groups of overlapping windows formed, per call
inline constexpr uint32_t kMaxFacePyramidLevels = 48;  //!< pyramid levels per call
inline constexpr uint32_t kMaxHaarFeatures = 3072;     //!< a compiled-in Haar cascade's features
inline constexpr uint32_t kMaxLbpFeatures = 512;       //!< a compiled-in LBP cascade's features

// ---- Renderer (render/) --------------------------------------------------------------------------
inline constexpr uint32_t kMaxMeshVertices = 1024;  //!< the static meshes' vertices (die, sphere, pips), built once
inline constexpr uint32_t kMaxMeshIndices = 4096;   //!< and their indices
inline constexpr uint32_t kMaxStandInDice = 64;     //!< the renderer's stand-in scene's wall (no physics)

// ---- Simulated board (drivers/sim) ----------------------------------------------------------------
inline constexpr uint32_t kMaxSensorFaults = 32;   //!< entries of a run's sensor fault script
inline constexpr uint32_t kMaxFaceLostFaults = 8;  //!< of its face-lost windows (the application's webcam side)

// ---- Black box (firmware/record) -----------------------------------------------------------------
inline constexpr uint32_t kMaxBlackBoxEntries = 8192;  //!< frames and events indexed in its memory window

// ---- Deadline-miss log --------------------------------------------------------------------------
inline constexpr uint32_t kMissRingRecords = 512;         //!< RT thread -> logger thread ring
inline constexpr uint64_t kMissLogMaxBytes = 8ull << 20;  //!< one file's cap before it rotates
inline constexpr uint32_t kMissLogKeepFiles = 4;          //!< rotated files kept: FILE.1 .. FILE.4

}  // namespace cfg
