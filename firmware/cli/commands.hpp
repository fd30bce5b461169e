// The backreach tool's subcommands. Each returns the process exit status: 0 it did what was asked, 1 it did
// not (bad file, write failure, fewer frames than asked; the reason on stderr), 2 usage error (replay: 3
// refused). main() turns a 0 into 1 when stdout could not be written.
#pragma once

#include "hal/geometry.hpp"

namespace drv::v4l2 {
class V4l2Io;
}

namespace cli {
int cmdDetect(int argc, char** argv);
int cmdSim(int argc, char** argv);
int cmdRun(int argc, char** argv);
//! The system calls `run` gives a UVC depth camera (null, the default: the real ones). Tests of the kiosk
//! board against an emulated camera set theirs before calling cmdRun().
void setRunUvcIo(drv::v4l2::V4l2Io* io);
//! Called by `run`'s start-up calibration on the kiosk board with each new target (index 0, 1, ...; -1 at
//! the end; null, the default: none). Tests of the kiosk against an emulated camera set theirs (its hand).
void setRunCalibrationTarget(void (*hook)(void* ctx, int index, hal::Vec3 target), void* ctx);
//! Ends the `run` in progress in this process as SIGTERM does (its watcher sees it within 100 ms), for tests
//! that run an endless one (--frames 0) in their own process. A request made before a run starts its board
//! is dropped: call it again until cmdRun() has returned.
void requestRunStop();
//! The executive frames done by the `run` in progress in this process (0 when none), as its watcher last saw
//! them (every 100 ms): how such a test knows that the run has gone on long enough.
unsigned long long runFramesDone();
//! The frames with a hand of the `run` in progress in this process (0 when none), seen as runFramesDone().
unsigned long long runHandFrames();
int cmdLog(int argc, char** argv);
int cmdRender(int argc, char** argv);
int cmdRecord(int argc, char** argv);
int cmdReplay(int argc, char** argv);
int cmdFace(int argc, char** argv);
int cmdTof(int argc, char** argv);
int cmdConfig(int argc, char** argv);
int cmdCalibrate(int argc, char** argv);
}  // namespace cli
