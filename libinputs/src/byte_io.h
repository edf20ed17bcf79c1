#pragma once
// Internal: small helpers shared by the point-cloud and mesh parsers (pure
// functions over a byte buffer) and writers.
#include <charconv>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

namespace gpis::inputs::detail {

// Scalar types of PLY ("char" ... "double", "int8" ... "float64") and PCD (TYPE x SIZE).
enum class Scalar { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };
int scalar_size(Scalar s);
// PLY type name -> Scalar; false when unknown.
bool ply_scalar(std::string_view name, Scalar* out);
const char* ply_scalar_name(Scalar s);
// Reads one scalar at p (scalar_size(s) bytes), swapping bytes when big_endian.
double read_scalar(const char* p, Scalar s, bool big_endian);
// Appends a value as the given scalar type.
void append_scalar(std::string& out, double value, Scalar s, bool big_endian);

// A line cursor over a text buffer: next() yields each line without its
// terminator ("\n" or "\r\n"), counting lines from 1.
class LineCursor {
 public:
  explicit LineCursor(std::string_view text, std::size_t offset = 0) : text_(text), pos_(offset) {}
  bool next(std::string_view* line);
  long line_number() const { return line_; }
  std::size_t offset() const { return pos_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  long line_ = 0;
};

// Splits on whitespace (and commas when `commas`), dropping empty tokens.
std::vector<std::string_view> split_tokens(std::string_view line, bool commas = false);
// Strict number parsing of a whole token (no trailing garbage); "nan"/"inf" parse as such.
bool parse_number(std::string_view token, double* value);
bool parse_integer(std::string_view token, long long* value);
std::string lower(std::string_view s);
// Shortest text that reads back to the same double.
std::string format_double(double v);

}  // namespace gpis::inputs::detail
