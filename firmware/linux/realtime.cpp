// mlockall + SCHED_FIFO + affinity for the control thread (nldo_fw/linux/realtime.hpp).
#include "nldo_fw/linux/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>

namespace nldo::fw::linux_app {
namespace {

// Touches 256 KiB of stack once after mlockall so the loop's deepest call chain never faults a
// stack page in (the control step itself needs a few KiB; this leaves a wide margin).
__attribute__((noinline)) void prefault_stack() noexcept {
  volatile unsigned char stack[256 * 1024];
  for (std::size_t i = 0; i < sizeof stack; i += 4096) stack[i] = 0;
}

}  // namespace

RealtimeStatus apply_realtime(const RealtimeRequest& request) noexcept {
  RealtimeStatus s;
  if (request.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      s.memory_locked = true;
      prefault_stack();
    } else {
      s.mlock_errno = errno;
    }
  }
  sched_param sp{};
  sp.sched_priority = request.priority;
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  if (rc == 0) s.fifo = true;
  else s.sched_errno = rc;
  if (request.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<unsigned>(request.cpu), &set);
    const int arc = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    if (arc == 0) s.pinned = true;
    else s.affinity_errno = arc;
  }
  return s;
}

RealtimeVerdict realtime_verdict(const RealtimeRequest& request, const RealtimeStatus& status, bool allow_non_rt) {
  RealtimeVerdict v;
  std::string problems;
  if (request.lock_memory && !status.memory_locked)
    problems += std::string("  mlockall(MCL_CURRENT|MCL_FUTURE) failed: ") + std::strerror(status.mlock_errno) +
                " (needs CAP_IPC_LOCK or 'memlock unlimited' in /etc/security/limits.conf)\n";
  if (!status.fifo)
    problems += std::string("  SCHED_FIFO priority ") + std::to_string(request.priority) +
                " refused: " + std::strerror(status.sched_errno) +
                " (needs CAP_SYS_NICE or 'rtprio " + std::to_string(request.priority) +
                "' in /etc/security/limits.conf; in a container also the cgroup's RT budget)\n";
  if (request.cpu >= 0 && !status.pinned)
    problems += "  pinning to CPU " + std::to_string(request.cpu) + " failed: " + std::strerror(status.affinity_errno) + "\n";
  if (problems.empty()) return v;
  v.degraded = true;
  if (allow_non_rt) {
    v.message = "warning: running WITHOUT the real-time setup (--allow-non-rt); expect jitter and overruns:\n" + problems;
    return v;
  }
  v.proceed = false;
  v.message = "error: the real-time setup failed and the controller refuses to run without it:\n" + problems +
              "  fix the privileges, or pass --allow-non-rt to run with SCHED_OTHER (simulation, development)\n";
  return v;
}

}  // namespace nldo::fw::linux_app
