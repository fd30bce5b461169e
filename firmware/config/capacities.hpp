// Every capacity and budget of the firmware in one place, so that a review can check them.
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
inline constexpr uint32_t kBudgetPixelUs = 1'500;     //!< amplitude + background + down-sample + cloud
inline constexpr uint32_t kBudgetKnnUs = 12'000;      //!< voxel grid build + exact kNN
inline constexpr uint32_t kBudgetOutlierUs = 3'000;
inline constexpr uint32_t kBudgetClusterUs = 2'000;
inline constexpr uint32_t kBudgetHandBoxUs = 500;     //!< PCA box, spheres, tracker
inline constexpr uint32_t kBudgetDetectionUs =
    kBudgetPixelUs + kBudgetKnnUs + kBudgetOutlierUs + kBudgetClusterUs + kBudgetHandBoxUs;
static_assert(kBudgetDetectionUs <= 20'000, "detection must leave the physics, render hand-off and health stages room");

// ---- The executive's frame: the stage table run every 45 ms -------------------------------------
inline constexpr uint32_t kBudgetAcquireUs = 500;    //!< take the latest ToF frame from the I/O thread's slot
inline constexpr uint32_t kBudgetDetectOtherUs = 300; //!< the pipeline's work outside its timed stages
inline constexpr uint32_t kBudgetPhysicsUs = 4'000;   //!< Box2D step of every slab (0.9 ms CPU on x86 with the hand in the wall)
inline constexpr uint32_t kBudgetPublishUs = 500;     //!< scene snapshot to the renderer
inline constexpr uint32_t kBudgetHealthUs = 200;      //!< heartbeat check and watchdog kicks
inline constexpr uint32_t kBudgetFrameUs = kBudgetAcquireUs + kBudgetDetectionUs + kBudgetDetectOtherUs +
                                           kBudgetPhysicsUs + kBudgetPublishUs + kBudgetHealthUs;
//! What the stage budgets leave free in every period: wake-up latency, preemption, a slow frame.
inline constexpr uint32_t kFrameSlackUs = static_cast<uint32_t>(kFramePeriodNs / 1000) - kBudgetFrameUs;
static_assert(kBudgetFrameUs + 10'000 <= kFramePeriodNs / 1000, "the stage budgets must leave at least 10 ms of slack");
//! Most stages in the executive's table (and in a deadline-miss record).
inline constexpr uint32_t kMaxExecStages = 14;

// ---- Deadline-miss log --------------------------------------------------------------------------
inline constexpr uint32_t kMissRingRecords = 512;          //!< RT thread -> logger thread ring
inline constexpr uint64_t kMissLogMaxBytes = 8ull << 20;   //!< one file's cap before it rotates
inline constexpr uint32_t kMissLogKeepFiles = 4;           //!< rotated files kept: FILE.1 .. FILE.4

}  // namespace cfg
