#include "rt_pipeline/exec/rt_thread.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace rt::exec {

RealtimeOutcome becomeRealtime(int priority, bool lock_memory) {
  RealtimeOutcome o;
  if (lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) o.memory_locked = true;
    else o.lock_errno = errno;
  }
  if (priority > 0) {
    const int lo = sched_get_priority_min(SCHED_FIFO), hi = sched_get_priority_max(SCHED_FIFO);
    sched_param sp{};
    sp.sched_priority = priority < lo ? lo : (priority > hi ? hi : priority);
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (rc == 0) {
      o.fifo = true;
      o.priority = sp.sched_priority;
    } else {
      o.sched_errno = rc;
    }
  }
  return o;
}

void describe(const RealtimeOutcome& o, char* buf, uint32_t size) {
  if (!buf || size == 0) return;
  char lock[96], fifo[128];
  if (o.memory_locked) std::snprintf(lock, sizeof lock, "memory locked");
  else if (o.lock_errno)
    std::snprintf(lock, sizeof lock, "WARNING mlockall refused (%s; needs CAP_IPC_LOCK or LimitMEMLOCK)",
                  std::strerror(o.lock_errno));
  else std::snprintf(lock, sizeof lock, "memory not locked (not requested)");
  if (o.fifo) std::snprintf(fifo, sizeof fifo, "SCHED_FIFO priority %d", o.priority);
  else if (o.sched_errno)
    std::snprintf(fifo, sizeof fifo,
                  "WARNING SCHED_FIFO refused (%s; needs CAP_SYS_NICE or LimitRTPRIO): normal priority",
                  std::strerror(o.sched_errno));
  else std::snprintf(fifo, sizeof fifo, "normal priority (real-time not requested)");
  std::snprintf(buf, size, "%s, %s", fifo, lock);
}

}  // namespace rt::exec
