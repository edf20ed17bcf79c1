#pragma once
// The results of a batch: a JSON Lines file, one complete line per finished item, each with
// "key" and "item" (see manifest.h). Restartable and never corrupt:
//  - each result is appended with one write(2) of the whole line and then fdatasync'd, so a
//    killed run leaves whole lines and at most one partial last line;
//  - opening an existing file recovers the finished items from its whole lines and truncates a
//    partial last line (a line that is whole but not one of this manifest's items is an error);
//  - finalize() rewrites the file sorted by item number (temporary file, then rename), so the
//    finished file has a deterministic order whatever order the items finished in;
//  - the file is locked (flock) while open, so two batches cannot write it at once.
#include <cstddef>
#include <mutex>
#include <string>
#include <vector>

#include "gpis/pipeline/manifest.h"

namespace gpis::pipeline {

// True when a result line says "outcome": "failed".
bool is_failed_line(const std::string& line);

class ResultLog {
 public:
  // Throws Io (cannot open or lock the file) or Input ("PATH:LINE: ..." for a line that is not a
  // result of `manifest`). `overwrite` discards what the file holds.
  ResultLog(std::string path, const Manifest& manifest, bool overwrite);
  ~ResultLog();
  ResultLog(const ResultLog&) = delete;
  ResultLog& operator=(const ResultLog&) = delete;

  bool finished(std::size_t item) const { return finished_[item]; }
  std::size_t finished_count() const;
  std::size_t recovered() const { return recovered_; }  // finished items found on opening
  std::size_t recovered_failed() const { return recovered_failed_; }  // of those, "outcome": "failed"
  std::size_t truncated_bytes() const { return truncated_bytes_; }  // of a partial last line

  // Thread-safe. `line` is one JSON object without a newline; Io error on a failed write.
  void append(std::size_t item, const std::string& line);
  // Rewrites the file in item order (atomically). Returns the number of lines.
  std::size_t finalize();
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  const Manifest& manifest_;
  int fd_ = -1;
  std::vector<bool> finished_;
  std::size_t recovered_ = 0, recovered_failed_ = 0, truncated_bytes_ = 0;
  mutable std::mutex mutex_;
};

}  // namespace gpis::pipeline
