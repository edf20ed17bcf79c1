#pragma once
// Batch execution (issue 8): many (object, grasp) items, each object fitted once.
//
// Work is handed out by object: a WorkSource gives a worker process the next object with its
// unfinished items (dynamically — objects differ in cost). Inside a process, run_worker runs
// them on `threads` threads with a small scheduler: a free thread takes a grasp of an object
// already fitted, else fits the next object from the source, else waits for a fit in flight.
// So one object's grasps spread over all threads, and the fits of several objects overlap.
// Results go to a ResultSink as complete JSON lines. Every thread runs BLAS and OpenMP on one
// thread, so each item's result is the same whatever the thread or process count.
//
// Each line is the `gpis grasp` report (grasp_job.h) plus "key", "item", "object_id",
// "grasp_id", "candidate" (generated candidates) and "outcome": "done", or "outcome":
// "failed" with "error" — a missing file, a bad grasp, an object that fails to fit — so one
// bad item never stops the batch. Every item uses the settings' seed.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "gpis/pipeline/manifest.h"
#include "gpis/pipeline/result_log.h"

namespace gpis::pipeline {

struct ObjectAssignment {
  std::size_t object = 0;
  std::vector<std::size_t> items;  // the object's unfinished items
};

// Hands out objects; thread-safe. nullopt: nothing is left.
class WorkSource {
 public:
  virtual ~WorkSource() = default;
  virtual std::optional<ObjectAssignment> next() = 0;
};

// Receives finished items; thread-safe.
class ResultSink {
 public:
  virtual ~ResultSink() = default;
  virtual void deliver(std::size_t item, const std::string& line) = 0;
};

// The manifest's objects in order, with only their unfinished items (objects with none are
// skipped). With several consumers (MPI ranks) the tail is split: once fewer objects remain than
// consumers, each request gets ceil(k / consumers) of the current object's k remaining items
// (guided scheduling), so no rank idles while another finishes a whole object. A rank that gets
// a second piece of an object it holds adds it to the fit it has; a piece may cost another rank
// one extra fit of that object.
class ManifestSource final : public WorkSource {
 public:
  ManifestSource(const Manifest& manifest, const ResultLog* already_finished, int consumers = 1);
  std::optional<ObjectAssignment> next() override;
  std::size_t pending_items() const { return pending_items_; }

 private:
  std::vector<ObjectAssignment> queue_;
  std::size_t next_ = 0, offset_ = 0, pending_items_ = 0;  // offset_: items of queue_[next_] handed out
  std::size_t consumers_;
  std::mutex mutex_;
};

// Counts finished items for progress lines; thread-safe.
class BatchProgress {
 public:
  explicit BatchProgress(std::size_t total);
  void add(bool failed);
  std::size_t done() const { return done_; }
  std::size_t failed() const { return failed_; }
  std::size_t total() const { return total_; }
  double seconds() const;
  // "12/40 items, 1 failed, 0.82 items/s, about 34 s left"
  std::string line() const;

 private:
  std::size_t total_;
  std::atomic<std::size_t> done_{0}, failed_{0};
  std::chrono::steady_clock::time_point start_;
};

struct WorkerOptions {
  int threads = 1;
};

// Runs everything `source` hands out; returns when it is exhausted and every item is delivered.
// Throws only for errors of the machinery (a sink that cannot write), not for failed items.
void run_worker(const Manifest& manifest, WorkSource& source, ResultSink& sink, const WorkerOptions& options);

// A ResultSink appending to a ResultLog and counting progress.
class LogSink final : public ResultSink {
 public:
  LogSink(ResultLog& log, BatchProgress& progress) : log_(log), progress_(progress) {}
  void deliver(std::size_t item, const std::string& line) override;

 private:
  ResultLog& log_;
  BatchProgress& progress_;
};

}  // namespace gpis::pipeline
