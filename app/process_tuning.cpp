#include "app/process_tuning.hpp"

#include <malloc.h>
#include <time.h>

#include <IpUtils.hpp>
#include <cstddef>
#include <new>
#ifdef TUBEGUARD_TCMALLOC
#include <gperftools/tcmalloc.h>
#endif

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

#ifdef TUBEGUARD_TCMALLOC
// tcmalloc packs small objects of one size class side by side in a span, and two threads that
// fill their caches from the same span get neighbours on one 64-byte cache line: Ipopt's small
// objects (its cached results' list nodes, its vectors' headers), written at every iteration,
// then move that line between the cores at every write (false sharing), and a campaign's second
// thread scaled to x1.73 where a second process reaches x1.95. Every C++ allocation rounded up
// to whole cache lines lands in a class whose objects start and end on line boundaries, so no
// line holds two threads' objects. These definitions in the executable interpose on
// libtcmalloc's (libipopt and libstdc++ call them through the PLT); the aligned forms stay
// tcmalloc's.
namespace {

constexpr std::size_t kLine = 64;

std::size_t whole_lines(std::size_t n) { return (n + (n == 0 ? kLine : kLine - 1)) & ~(kLine - 1); }

}  // namespace

void* operator new(std::size_t n) { return tc_new(whole_lines(n)); }
void* operator new[](std::size_t n) { return tc_newarray(whole_lines(n)); }
void* operator new(std::size_t n, const std::nothrow_t& t) noexcept {
  return tc_new_nothrow(whole_lines(n), t);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept {
  return tc_newarray_nothrow(whole_lines(n), t);
}
void operator delete(void* p) noexcept { tc_delete(p); }
void operator delete[](void* p) noexcept { tc_deletearray(p); }
void operator delete(void* p, std::size_t n) noexcept { tc_delete_sized(p, whole_lines(n)); }
void operator delete[](void* p, std::size_t n) noexcept { tc_deletearray_sized(p, whole_lines(n)); }
void operator delete(void* p, const std::nothrow_t& t) noexcept { tc_delete_nothrow(p, t); }
void operator delete[](void* p, const std::nothrow_t& t) noexcept { tc_deletearray_nothrow(p, t); }
#endif
