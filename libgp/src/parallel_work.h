#pragma once
// When a kernel loop is worth OpenMP's threads. Below kMinParallelEvaluations kernel evaluations
// the loop runs on the calling thread: waking the pool costs more than it saves, and the woken
// workers then spin (libgomp's default wait policy: about 10 ms on the 2-core machine of
// docs/benchmarks.md) on the cores that OpenBLAS's threads need for the factorisation and solves
// that follow. Small fits therefore never start the pool (docs/benchmarks.md, "small fits").
namespace gpis::gp {

constexpr double kMinParallelEvaluations = 1 << 18;

inline bool worth_threads(double kernel_evaluations) { return kernel_evaluations >= kMinParallelEvaluations; }

}  // namespace gpis::gp
