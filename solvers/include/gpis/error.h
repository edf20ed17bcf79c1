#pragma once
// The error contract of every gpis library (see docs/errors.md). It lives in
// the lowest layer (solvers) so every library can use it.
// Library calls never exit; they throw one of these, or return a status.
#include <stdexcept>
#include <string>

namespace gpis {

enum class ErrorCategory {
  Usage,      // a bad flag or parameter value
  Input,      // a malformed or unreadable file, non-finite data
  Numerical,  // not positive definite after the allowed jitter, no convergence
  Io,         // cannot write an output
};

// Exit code a command-line tool returns for each category.
inline int exit_code(ErrorCategory category) {
  switch (category) {
    case ErrorCategory::Usage: return 2;
    case ErrorCategory::Input: return 3;
    case ErrorCategory::Numerical: return 4;
    case ErrorCategory::Io: return 5;
  }
  return 1;
}

class Error : public std::runtime_error {
 public:
  Error(ErrorCategory category, const std::string& message)
      : std::runtime_error(message), category_(category) {}
  ErrorCategory category() const { return category_; }

 private:
  ErrorCategory category_;
};

// "file:line: what is wrong (what was expected)"; line <= 0 omits the line.
inline std::string located(const std::string& file, long line, const std::string& what) {
  std::string out = file;
  if (line > 0) out += ":" + std::to_string(line);
  return out + ": " + what;
}

inline Error usage_error(const std::string& m) { return Error(ErrorCategory::Usage, m); }
inline Error input_error(const std::string& m) { return Error(ErrorCategory::Input, m); }
inline Error numerical_error(const std::string& m) { return Error(ErrorCategory::Numerical, m); }
inline Error io_error(const std::string& m) { return Error(ErrorCategory::Io, m); }

}  // namespace gpis
