#include "app/process_tuning.hpp"

#include <malloc.h>
#include <time.h>

#include <IpUtils.hpp>

namespace tubeguard::app {

void tune_process() {
  // 64 MiB: far above any MUMPS workspace of the scenarios' horizons.
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 128 << 20);
}

}  // namespace tubeguard::app

// Ipopt 3.11 times every task of every iteration with CpuTime() and SysTime(), each a
// getrusage() system call: ~1600 calls per closed-loop step. These definitions in the
// executable interpose on libipopt's (it calls them through the PLT) and read the vDSO
// monotonic clock instead, with no system call. CpuTime() thus becomes wall time, which is
// never less than the CPU time of a single-threaded solve: max_cpu_time can only fire earlier.
// Linking this file is the opt-in; it must be linked into the executable, not a shared library.
namespace Ipopt {

Number CpuTime() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<Number>(t.tv_sec) + 1e-9 * static_cast<Number>(t.tv_nsec);
}

Number SysTime() { return 0.0; }

}  // namespace Ipopt
