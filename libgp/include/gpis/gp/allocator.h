#pragma once
// Process-wide glibc malloc setting for programs that allocate and free many MB-sized matrices
// (the grasp pipeline does, per line of action and per Monte Carlo batch). By default glibc
// serves such blocks with fresh mmap'd pages and returns them on free, so every use pays page
// faults (which also serialise a process's threads); that had cost about half of `gpis batch`'s
// run time (docs/benchmarks.md). This serves every block from the heap and keeps up to 256 MB of
// freed memory for reuse. The `gpis` tool calls it first thing; an embedding program may too.
// It does nothing when the user set glibc.malloc tunables (GLIBC_TUNABLES): theirs win.
namespace gpis::gp {

void keep_freed_memory_for_reuse();

}  // namespace gpis::gp
