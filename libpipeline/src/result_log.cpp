#include "gpis/pipeline/result_log.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>
#include <unordered_map>

#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"

namespace gpis::pipeline {
namespace {

std::string errno_text() { return std::strerror(errno); }

// The whole file's bytes.
std::string read_all(int fd, const std::string& path) {
  std::string data;
  if (::lseek(fd, 0, SEEK_SET) < 0) throw io_error(path + ": cannot read (" + errno_text() + ")");
  char buffer[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw io_error(path + ": cannot read (" + errno_text() + ")");
    }
    if (n == 0) break;
    data.append(buffer, static_cast<std::size_t>(n));
  }
  return data;
}

// The item number of one whole line, checked against the manifest; Input error naming the line.
std::size_t item_of(const std::string& line, const std::string& where,
                    const std::unordered_map<std::string, std::size_t>& index_of_key) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(line);
  } catch (const nlohmann::json::exception&) {
    throw input_error(where + ": not a JSON result line (is this the output of a gpis batch?)");
  }
  if (!j.is_object() || !j.contains("key") || !j["key"].is_string())
    throw input_error(where + ": a result line without \"key\" (is this the output of a gpis batch?)");
  const auto it = index_of_key.find(j["key"].get<std::string>());
  if (it == index_of_key.end())
    throw input_error(where + ": item '" + j["key"].get<std::string>() +
                      "' is not in this manifest (the output of another batch? use another --out or --overwrite)");
  return it->second;
}

}  // namespace

bool is_failed_line(const std::string& line) { return line.find("\"outcome\":\"failed\"") != std::string::npos; }

ResultLog::ResultLog(std::string path, const Manifest& manifest, bool overwrite)
    : path_(std::move(path)), manifest_(manifest), finished_(manifest.items.size(), false) {
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw io_error(path_ + ": cannot open the results file (" + errno_text() + ")");
  struct stat st {};
  if (::fstat(fd_, &st) == 0 && !S_ISREG(st.st_mode)) {
    ::close(fd_);
    throw io_error(path_ + ": not a regular file");
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd_);
    throw io_error(path_ + ": in use by another gpis batch (locked)");
  }
  try {
    if (overwrite) {
      if (::ftruncate(fd_, 0) != 0) throw io_error(path_ + ": cannot truncate (" + errno_text() + ")");
      return;
    }
    const std::string data = read_all(fd_, path_);
    std::unordered_map<std::string, std::size_t> index_of_key;
    for (std::size_t i = 0; i < manifest.items.size(); ++i) index_of_key.emplace(manifest.items[i].key, i);
    std::size_t begin = 0, line_number = 0;
    while (begin < data.size()) {
      const std::size_t end = data.find('\n', begin);
      if (end == std::string::npos) break;  // a partial last line: truncated below
      ++line_number;
      const std::string line = data.substr(begin, end - begin);
      const std::size_t item = item_of(line, path_ + ":" + std::to_string(line_number), index_of_key);
      if (!finished_[item]) {
        finished_[item] = true;
        ++recovered_;
        if (is_failed_line(line)) ++recovered_failed_;
      }
      begin = end + 1;
    }
    if (begin < data.size()) {
      truncated_bytes_ = data.size() - begin;
      if (::ftruncate(fd_, static_cast<off_t>(begin)) != 0)
        throw io_error(path_ + ": cannot truncate a partial last line (" + errno_text() + ")");
    }
  } catch (...) {
    ::close(fd_);
    throw;
  }
}

ResultLog::~ResultLog() {
  if (fd_ >= 0) ::close(fd_);  // also releases the lock
}

std::size_t ResultLog::finished_count() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::size_t n = 0;
  for (bool f : finished_) n += f;
  return n;
}

void ResultLog::append(std::size_t item, const std::string& line) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_[item]) return;  // delivered twice (cannot happen with one dispenser): keep the first
  const std::string whole = line + "\n";
  std::size_t written = 0;
  while (written < whole.size()) {
    const ssize_t n = ::write(fd_, whole.data() + written, whole.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw io_error(path_ + ": cannot append a result (" + errno_text() + ")");
    }
    written += static_cast<std::size_t>(n);
  }
  if (::fdatasync(fd_) != 0) throw io_error(path_ + ": cannot sync (" + errno_text() + ")");
  finished_[item] = true;
}

std::size_t ResultLog::finalize() {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string data = read_all(fd_, path_);
  std::unordered_map<std::string, std::size_t> index_of_key;
  for (std::size_t i = 0; i < manifest_.items.size(); ++i) index_of_key.emplace(manifest_.items[i].key, i);
  std::map<std::size_t, std::string> sorted;  // the first line of each item
  std::size_t begin = 0, line_number = 0;
  while (begin < data.size()) {
    std::size_t end = data.find('\n', begin);
    if (end == std::string::npos) end = data.size();
    ++line_number;
    const std::string line = data.substr(begin, end - begin);
    sorted.emplace(item_of(line, path_ + ":" + std::to_string(line_number), index_of_key), line);
    begin = end + 1;
  }
  std::string out;
  for (const auto& [item, line] : sorted) out += line + "\n";
  if (out != data) gp::write_file_atomically(path_, out);
  // The rename replaced the file this descriptor (and its lock) refers to; reopen the new one.
  const int fd = ::open(path_.c_str(), O_RDWR | O_APPEND | O_CLOEXEC);
  if (fd >= 0) {
    ::close(fd_);
    fd_ = fd;
    (void)::flock(fd_, LOCK_EX | LOCK_NB);
  }
  return sorted.size();
}

}  // namespace gpis::pipeline
