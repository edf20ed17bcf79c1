// Internal byte and text helpers of the cloud and mesh parsers (byte_io.h).
#include "byte_io.h"

#include <cctype>
#include <cmath>

#include "gpis/error.h"

namespace gpis::inputs::detail {

int scalar_size(Scalar s) {
  switch (s) {
    case Scalar::Int8: case Scalar::UInt8: return 1;
    case Scalar::Int16: case Scalar::UInt16: return 2;
    case Scalar::Int32: case Scalar::UInt32: case Scalar::Float32: return 4;
    case Scalar::Float64: return 8;
  }
  return 0;
}

bool ply_scalar(std::string_view name, Scalar* out) {
  struct Entry { const char* a; const char* b; Scalar s; };
  static const Entry table[] = {{"char", "int8", Scalar::Int8},        {"uchar", "uint8", Scalar::UInt8},
                                {"short", "int16", Scalar::Int16},     {"ushort", "uint16", Scalar::UInt16},
                                {"int", "int32", Scalar::Int32},       {"uint", "uint32", Scalar::UInt32},
                                {"float", "float32", Scalar::Float32}, {"double", "float64", Scalar::Float64}};
  for (const auto& e : table) {
    if (name == e.a || name == e.b) {
      *out = e.s;
      return true;
    }
  }
  return false;
}

const char* ply_scalar_name(Scalar s) {
  switch (s) {
    case Scalar::Int8: return "char";
    case Scalar::UInt8: return "uchar";
    case Scalar::Int16: return "short";
    case Scalar::UInt16: return "ushort";
    case Scalar::Int32: return "int";
    case Scalar::UInt32: return "uint";
    case Scalar::Float32: return "float";
    case Scalar::Float64: return "double";
  }
  return "?";
}

namespace {
template <class T>
T load(const char* p, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) {
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  }
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}
template <class T>
void store(std::string& out, T v, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (swap) {
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  }
  out.append(reinterpret_cast<const char*>(b), sizeof(T));
}
constexpr bool kHostBigEndian = false;  // the project builds on little-endian hosts (x86-64, aarch64)
}  // namespace

double read_scalar(const char* p, Scalar s, bool big_endian) {
  const bool swap = big_endian != kHostBigEndian;
  switch (s) {
    case Scalar::Int8: return load<std::int8_t>(p, false);
    case Scalar::UInt8: return load<std::uint8_t>(p, false);
    case Scalar::Int16: return load<std::int16_t>(p, swap);
    case Scalar::UInt16: return load<std::uint16_t>(p, swap);
    case Scalar::Int32: return load<std::int32_t>(p, swap);
    case Scalar::UInt32: return load<std::uint32_t>(p, swap);
    case Scalar::Float32: return load<float>(p, swap);
    case Scalar::Float64: return load<double>(p, swap);
  }
  return 0.0;
}

void append_scalar(std::string& out, double value, Scalar s, bool big_endian) {
  const bool swap = big_endian != kHostBigEndian;
  switch (s) {
    case Scalar::Int8: store(out, static_cast<std::int8_t>(value), false); break;
    case Scalar::UInt8: store(out, static_cast<std::uint8_t>(value), false); break;
    case Scalar::Int16: store(out, static_cast<std::int16_t>(value), swap); break;
    case Scalar::UInt16: store(out, static_cast<std::uint16_t>(value), swap); break;
    case Scalar::Int32: store(out, static_cast<std::int32_t>(value), swap); break;
    case Scalar::UInt32: store(out, static_cast<std::uint32_t>(value), swap); break;
    case Scalar::Float32: store(out, static_cast<float>(value), swap); break;
    case Scalar::Float64: store(out, value, swap); break;
  }
}

bool LineCursor::next(std::string_view* line) {
  if (pos_ >= text_.size()) return false;
  const std::size_t end = text_.find('\n', pos_);
  const std::size_t stop = end == std::string_view::npos ? text_.size() : end;
  std::string_view l = text_.substr(pos_, stop - pos_);
  if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
  pos_ = end == std::string_view::npos ? text_.size() : end + 1;
  ++line_;
  *line = l;
  return true;
}

std::vector<std::string_view> split_tokens(std::string_view line, bool commas) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  auto sep = [&](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v' || (commas && c == ','); };
  while (i < line.size()) {
    while (i < line.size() && sep(line[i])) ++i;
    std::size_t j = i;
    while (j < line.size() && !sep(line[j])) ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_number(std::string_view token, double* value) {
  if (token.empty()) return false;
  const char* b = token.data();
  const char* e = b + token.size();
  if (*b == '+') ++b;  // from_chars rejects a leading '+'
  const auto r = std::from_chars(b, e, *value);
  return r.ec == std::errc() && r.ptr == e;
}

bool parse_integer(std::string_view token, long long* value) {
  if (token.empty()) return false;
  const char* b = token.data();
  const char* e = b + token.size();
  if (*b == '+') ++b;
  const auto r = std::from_chars(b, e, *value);
  return r.ec == std::errc() && r.ptr == e;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}


std::string format_double(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

}  // namespace gpis::inputs::detail
