// Real-time set-up of the executive's thread: memory locked (mlockall) and SCHED_FIFO where the process
// is permitted (CAP_SYS_NICE / RLIMIT_RTPRIO, CAP_IPC_LOCK / RLIMIT_MEMLOCK; the systemd unit grants them).
// Where it is not, the thread stays at normal priority and the outcome says so, so the caller can warn;
// the firmware still runs, with worse jitter.
#pragma once

#include <cstdint>

namespace rt::exec {

struct RealtimeOutcome {
  bool memory_locked = false;
  bool fifo = false;
  int priority = 0;     //!< the SCHED_FIFO priority granted (0 when not)
  int lock_errno = 0;   //!< errno of mlockall when it failed
  int sched_errno = 0;  //!< errno of pthread_setschedparam when it failed
};

//! Applies the set-up to the calling thread (mlockall is process-wide). `priority` 1..99; 0 skips
//! SCHED_FIFO. `lock_memory` false skips mlockall.
RealtimeOutcome becomeRealtime(int priority, bool lock_memory);

//! One line for the log: what was granted, or what was refused and why, with the fix.
void describe(const RealtimeOutcome& o, char* buf, uint32_t size);

}  // namespace rt::exec
