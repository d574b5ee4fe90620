// Process-wide settings that make the engine's solves cheaper. They belong to the program,
// not to the engine (which is pure), so main() of every program that steps sessions (the
// server, the CLI, the benchmarks) should call tune_process() once, before any session.
#pragma once

namespace tubeguard::app {

// MUMPS allocates and frees its workspaces at every factorization; with glibc's default
// dynamic thresholds those large blocks are mmap'ed / trimmed back to the kernel each time
// (munmap, malloc_trim, page faults). Keeping them in the heap avoids the system calls.
void tune_process();

}  // namespace tubeguard::app
