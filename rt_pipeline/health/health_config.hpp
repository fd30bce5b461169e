// The health supervisor's thresholds and output rates: every default in one place (see README.md).
#pragma once

#include <cstdint>

#include "firmware/config/capacities.hpp"

namespace rt::health {

inline constexpr int64_t kMs = 1'000'000;

//! Most supervised threads and hardware watchdogs (firmware/config/capacities.hpp).
inline constexpr uint32_t kMaxThreads = cfg::kMaxSupervisedThreads;
inline constexpr uint32_t kMaxWatchdogs = cfg::kMaxWatchdogs;
//! Longest thread name kept (longer names are truncated).
inline constexpr uint32_t kThreadNameChars = 15;

//! A supervised thread's name and thresholds. A heartbeat older than warn_ns is late (Warning: the kiosk
//! is degraded, kicks continue); older than fatal_ns the thread is hung or dead (Fatal: kicks stop).
struct ThreadThresholds {
  const char* name;
  int64_t warn_ns;
  int64_t fatal_ns;
};

//! The firmware's threads. Each beats once per loop iteration, including idle waits and reconnect back-off,
//! so that only a thread that is truly blocked or gone exceeds its fatal threshold.
inline constexpr ThreadThresholds kExecutiveThread{"executive", 2 * cfg::kFramePeriodNs, 1'000 * kMs};
inline constexpr ThreadThresholds kTofIoThread{"tof_io", 250 * kMs, 2'000 * kMs};
inline constexpr ThreadThresholds kCamIoThread{"cam_io", 250 * kMs, 2'000 * kMs};
inline constexpr ThreadThresholds kRenderThread{"render", 100 * kMs, 2'000 * kMs};
inline constexpr ThreadThresholds kLoggerThread{"logger", 1'000 * kMs, 5'000 * kMs};
//! The detection's pool workers ("worker1", ...): the executive beats for each one that is idle after the
//! detection (a worker still busy on its range then has stalled; its stage already faulted). Their fatal
//! threshold follows the executive's when that is raised (health.executive_fatal_ms): the beats come from
//! the executive's frame.
inline constexpr ThreadThresholds kWorkerThread{"worker", 2 * cfg::kFramePeriodNs, 1'000 * kMs};

//! Timeout requested from /dev/watchdog (the driver may grant another; the supervisor uses the granted one).
inline constexpr uint32_t kDefaultHwWatchdogTimeoutS = 10;
//! systemd's WatchdogSec= the unit file should set (the supervisor uses whatever WATCHDOG_USEC grants).
inline constexpr uint32_t kRecommendedSystemdWatchdogS = 10;

//! The status LED's patterns: 16 slots of kLedSlotNs each (a 2 s cycle), bit i = LED on in slot i.
inline constexpr int64_t kLedSlotNs = 125 * kMs;
inline constexpr uint16_t kLedStarting = 0x0001;  //!< a short blip every 2 s
inline constexpr uint16_t kLedOk = 0xFFFF;        //!< steady on
inline constexpr uint16_t kLedDegraded = 0x00FF;  //!< slow blink: 1 s on, 1 s off
inline constexpr uint16_t kLedFault = 0x5555;     //!< fast blink: 4 Hz
inline constexpr uint16_t kLedStopped = 0x0000;   //!< off

}  // namespace rt::health
