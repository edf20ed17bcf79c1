// The PLY parser shared by the cloud and mesh readers (ply_format.h).
// Format reference: Greg Turk's PLY description (ascii, binary_little_endian,
// binary_big_endian 1.0; element / property / property list headers).
#include "ply_format.h"

#include <algorithm>
#include <cmath>

#include "byte_io.h"
#include "gpis/error.h"

namespace gpis::inputs::detail {
namespace {

struct Property {
  std::string name;
  bool is_list = false;
  Scalar type = Scalar::Float32;        // scalar type, or the list's item type
  Scalar count_type = Scalar::UInt8;    // list only
};

struct Element {
  std::string name;
  long long count = 0;
  long header_line = 0;
  std::vector<Property> properties;
  // Bytes per instance when there are no lists, else -1.
  long long fixed_size() const {
    long long s = 0;
    for (const auto& p : properties) {
      if (p.is_list) return -1;
      s += scalar_size(p.type);
    }
    return s;
  }
};

std::string at_byte(const std::string& source, std::size_t offset, const std::string& what) {
  return source + ": byte " + std::to_string(offset) + ": " + what;
}

// Where the vertex's attributes go.
struct VertexSlots {
  int x = -1, y = -1, z = -1, nx = -1, ny = -1, nz = -1;
  bool normals() const { return nx >= 0; }
};

void check_vertex(const std::string& where, Eigen::MatrixXd& points, Eigen::MatrixXd& normals, Eigen::Index i,
                  long long count) {
  for (int d = 0; d < 3; ++d) {
    if (!std::isfinite(points(d, i))) {
      throw input_error(where + ": vertex " + std::to_string(i) + " of " + std::to_string(count) +
                        ": non-finite coordinate (expected finite x, y, z)");
    }
  }
  if (normals.cols() > 0) {
    const double len = normals.col(i).norm();
    if (!std::isfinite(len) || len == 0.0) {
      throw input_error(where + ": vertex " + std::to_string(i) + ": normal " +
                        (std::isfinite(len) ? "of zero length" : "not finite") +
                        " (expected a non-zero normal nx, ny, nz)");
    }
    normals.col(i) /= len;
  }
}

}  // namespace

PlyContents parse_ply(std::string_view bytes, const std::string& source, bool want_faces) {
  LineCursor cursor(bytes);
  std::string_view line;
  if (!cursor.next(&line) || line != "ply") {
    throw input_error(located(source, 1, "not a PLY file (expected 'ply' on the first line)"));
  }
  enum class Encoding { Ascii, Little, Big } encoding = Encoding::Ascii;
  bool have_format = false, ended = false;
  std::vector<Element> elements;
  while (cursor.next(&line)) {
    const long ln = cursor.line_number();
    const auto tok = split_tokens(line);
    if (tok.empty()) continue;
    if (tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "end_header") {
      ended = true;
      break;
    }
    if (tok[0] == "format") {
      if (tok.size() != 3) throw input_error(located(source, ln, "expected 'format <encoding> 1.0'"));
      if (tok[1] == "ascii") encoding = Encoding::Ascii;
      else if (tok[1] == "binary_little_endian") encoding = Encoding::Little;
      else if (tok[1] == "binary_big_endian") encoding = Encoding::Big;
      else {
        throw input_error(located(source, ln, "unknown PLY format '" + std::string(tok[1]) +
                                                  "' (expected ascii, binary_little_endian or binary_big_endian)"));
      }
      if (tok[2] != "1.0") throw input_error(located(source, ln, "PLY version '" + std::string(tok[2]) + "' (expected 1.0)"));
      have_format = true;
    } else if (tok[0] == "element") {
      long long n = 0;
      if (tok.size() != 3 || !parse_integer(tok[2], &n) || n < 0) {
        throw input_error(located(source, ln, "expected 'element <name> <count>' with a count >= 0"));
      }
      for (const auto& e : elements) {  // a second 'vertex' would mix two elements' property slots
        if (e.name == tok[1]) {
          throw input_error(located(source, ln, "element '" + e.name + "' declared twice (expected each element once)"));
        }
      }
      elements.push_back({std::string(tok[1]), n, ln, {}});
    } else if (tok[0] == "property") {
      if (elements.empty()) throw input_error(located(source, ln, "property before any element"));
      Property p;
      if (tok.size() == 5 && tok[1] == "list") {
        p.is_list = true;
        if (!ply_scalar(tok[2], &p.count_type) || !ply_scalar(tok[3], &p.type) || p.count_type == Scalar::Float32 ||
            p.count_type == Scalar::Float64) {
          throw input_error(located(source, ln, "bad list property types (expected 'property list <integer type> <type> <name>')"));
        }
        p.name = std::string(tok[4]);
      } else if (tok.size() == 3) {
        if (!ply_scalar(tok[1], &p.type)) {
          throw input_error(located(source, ln, "unknown property type '" + std::string(tok[1]) +
                                                    "' (expected char, uchar, short, ushort, int, uint, float, double)"));
        }
        p.name = std::string(tok[2]);
      } else {
        throw input_error(located(source, ln, "expected 'property <type> <name>' or 'property list <type> <type> <name>'"));
      }
      elements.back().properties.push_back(p);
    } else {
      throw input_error(located(source, ln, "unknown header keyword '" + std::string(tok[0]) + "'"));
    }
  }
  if (!ended) throw input_error(located(source, cursor.line_number(), "PLY header without 'end_header'"));
  if (!have_format) throw input_error(located(source, 2, "PLY header without a 'format' line"));

  PlyContents out;
  const Element* vertex = nullptr;
  VertexSlots slots;
  for (const auto& e : elements) {
    if (e.name != "vertex") continue;
    vertex = &e;
    for (int k = 0; k < static_cast<int>(e.properties.size()); ++k) {
      const auto& p = e.properties[static_cast<std::size_t>(k)];
      int* slot = p.name == "x" ? &slots.x : p.name == "y" ? &slots.y : p.name == "z" ? &slots.z
                : p.name == "nx" ? &slots.nx : p.name == "ny" ? &slots.ny : p.name == "nz" ? &slots.nz : nullptr;
      if (slot == nullptr) continue;
      if (p.is_list) throw input_error(located(source, e.header_line, "vertex property '" + p.name + "' is a list (expected a scalar)"));
      *slot = k;
    }
  }
  if (vertex == nullptr) throw input_error(located(source, 0, "no 'vertex' element in the PLY header"));
  if (slots.x < 0 || slots.y < 0 || slots.z < 0) {
    throw input_error(located(source, vertex->header_line, "vertex element without x, y and z properties"));
  }
  const int nnormal = (slots.nx >= 0) + (slots.ny >= 0) + (slots.nz >= 0);
  if (nnormal != 0 && nnormal != 3) {
    throw input_error(located(source, vertex->header_line, "vertex element with only some of nx, ny, nz (expected all three or none)"));
  }

  const std::size_t body = cursor.offset();
  const std::size_t total = bytes.size();
  // Allocation bounded by the file size (a header may lie about counts).
  const Eigen::Index nv = static_cast<Eigen::Index>(std::min<long long>(vertex->count, static_cast<long long>(total)));
  out.points.resize(3, nv);
  out.normals.resize(3, nnormal == 3 ? nv : 0);
  const bool keep_faces = want_faces;
  for (const auto& e : elements) {
    if (e.name == "face") out.has_face_element = true;
  }

  std::vector<double> values;  // scalar properties of one instance
  if (encoding == Encoding::Ascii) {
    LineCursor body_lines(bytes, body);
    long line_offset = cursor.line_number();
    auto next_data_line = [&](std::vector<std::string_view>* tok) {
      std::string_view l;
      while (body_lines.next(&l)) {
        *tok = split_tokens(l);
        if (!tok->empty()) return true;
      }
      return false;
    };
    std::vector<std::string_view> tok;
    for (const auto& e : elements) {
      const bool is_vertex = &e == vertex;
      const bool is_face = keep_faces && e.name == "face";
      for (long long i = 0; i < e.count; ++i) {
        const long ln = line_offset + body_lines.line_number() + 1;
        if (!next_data_line(&tok)) {
          throw input_error(located(source, ln, "file ends at " + e.name + " " + std::to_string(i) + " of " +
                                                    std::to_string(e.count) + " declared by the header"));
        }
        const long here = line_offset + body_lines.line_number();
        std::size_t t = 0;
        values.assign(e.properties.size(), 0.0);
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const auto& p = e.properties[k];
          double v = 0.0;
          if (t >= tok.size() || !parse_number(tok[t], &v)) {
            throw input_error(located(source, here, e.name + " " + std::to_string(i) + ": " +
                                                        (t >= tok.size() ? "too few values" : "'" + std::string(tok[t]) + "' is not a number") +
                                                        " (expected property '" + p.name + "')"));
          }
          ++t;
          if (!p.is_list) {
            values[k] = v;
            continue;
          }
          if (v < 0 || v != std::floor(v) || v > 1e9) {
            throw input_error(located(source, here, e.name + " " + std::to_string(i) + ": list length '" +
                                                        std::string(tok[t - 1]) + "' (expected a count >= 0)"));
          }
          const auto len = static_cast<std::size_t>(v);
          if (t + len > tok.size()) {
            throw input_error(located(source, here, e.name + " " + std::to_string(i) + ": list '" + p.name + "' declares " +
                                                        std::to_string(len) + " items, " + std::to_string(tok.size() - t) + " present"));
          }
          const bool take = is_face && (p.name == "vertex_indices" || p.name == "vertex_index");
          for (std::size_t q = 0; q < len; ++q, ++t) {
            long long idx = 0;
            double dv = 0.0;
            if (!parse_integer(tok[t], &idx)) {
              if (!parse_number(tok[t], &dv)) {
                throw input_error(located(source, here, e.name + " " + std::to_string(i) + ": '" + std::string(tok[t]) + "' is not a number"));
              }
              // Out of long long's range is UB to convert; -1 is rejected as an index later.
              idx = std::fabs(dv) < 9.0e18 ? static_cast<long long>(dv) : -1;
            }
            if (take) out.face_indices.push_back(idx);
          }
          if (take) out.face_offsets.push_back(static_cast<long long>(out.face_indices.size()));
        }
        if (t != tok.size()) {
          throw input_error(located(source, here, e.name + " " + std::to_string(i) + ": " + std::to_string(tok.size()) +
                                                      " values, more than its properties (expected " + std::to_string(t) + ")"));
        }
        if (is_vertex) {
          const auto j = static_cast<Eigen::Index>(i);
          out.points.col(j) << values[static_cast<std::size_t>(slots.x)], values[static_cast<std::size_t>(slots.y)],
              values[static_cast<std::size_t>(slots.z)];
          if (nnormal == 3) {
            out.normals.col(j) << values[static_cast<std::size_t>(slots.nx)], values[static_cast<std::size_t>(slots.ny)],
                values[static_cast<std::size_t>(slots.nz)];
          }
          check_vertex(source + ":" + std::to_string(here), out.points, out.normals, j, e.count);
        }
      }
    }
    if (next_data_line(&tok)) {
      throw input_error(located(source, line_offset + body_lines.line_number(),
                                "more data than the header declares (expected the file to end after " +
                                    std::to_string(elements.empty() ? 0 : elements.back().count) + " " +
                                    (elements.empty() ? std::string("elements") : elements.back().name) + " elements)"));
    }
    return out;
  }

  const bool big = encoding == Encoding::Big;
  std::size_t pos = body;
  for (const auto& e : elements) {
    const bool is_vertex = &e == vertex;
    const bool is_face = keep_faces && e.name == "face";
    const long long fs = e.fixed_size();
    if (fs >= 0 && static_cast<unsigned long long>(e.count) * static_cast<unsigned long long>(fs) > total - pos) {
      const std::size_t complete = fs > 0 ? (total - pos) / static_cast<std::size_t>(fs) : 0;
      throw input_error(at_byte(source, pos + complete * static_cast<std::size_t>(fs),
                                "truncated binary PLY: " + e.name + " " + std::to_string(complete) + " of " +
                                    std::to_string(e.count) + " declared by the header needs " + std::to_string(fs) +
                                    " bytes, " + std::to_string(total - pos - complete * static_cast<std::size_t>(fs)) +
                                    " left"));
    }
    if (!is_vertex && !is_face && fs >= 0) {  // skip a fixed-size element whole
      pos += static_cast<std::size_t>(e.count * fs);
      continue;
    }
    values.assign(e.properties.size(), 0.0);
    for (long long i = 0; i < e.count; ++i) {
      const std::size_t start = pos;
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const auto& p = e.properties[k];
        if (!p.is_list) {
          const auto sz = static_cast<std::size_t>(scalar_size(p.type));
          if (sz > total - pos) {
            throw input_error(at_byte(source, pos, "truncated binary PLY: " + e.name + " " + std::to_string(i) + " of " +
                                                       std::to_string(e.count) + " declared by the header is cut off"));
          }
          values[k] = read_scalar(bytes.data() + pos, p.type, big);
          pos += sz;
          continue;
        }
        const auto csz = static_cast<std::size_t>(scalar_size(p.count_type));
        if (csz > total - pos) {
          throw input_error(at_byte(source, pos, "truncated binary PLY: " + e.name + " " + std::to_string(i) + " of " +
                                                     std::to_string(e.count) + " declared by the header is cut off"));
        }
        const double len_d = read_scalar(bytes.data() + pos, p.count_type, big);
        if (len_d < 0) throw input_error(at_byte(source, pos, e.name + " " + std::to_string(i) + ": negative list length"));
        pos += csz;
        const auto len = static_cast<std::size_t>(len_d);
        const auto isz = static_cast<std::size_t>(scalar_size(p.type));
        if (len > (total - pos) / isz) {
          throw input_error(at_byte(source, pos, "truncated binary PLY: " + e.name + " " + std::to_string(i) +
                                                     " declares " + std::to_string(len) + " list items, " +
                                                     std::to_string((total - pos) / isz) + " fit in the rest of the file"));
        }
        const bool take = is_face && (p.name == "vertex_indices" || p.name == "vertex_index");
        if (take) {
          for (std::size_t q = 0; q < len; ++q) {
            const double index = read_scalar(bytes.data() + pos + q * isz, p.type, big);
            out.face_indices.push_back(std::fabs(index) < 9.0e18 ? static_cast<long long>(index) : -1);  // as above
          }
          out.face_offsets.push_back(static_cast<long long>(out.face_indices.size()));
        }
        pos += len * isz;
      }
      if (is_vertex) {
        const auto j = static_cast<Eigen::Index>(i);
        out.points(0, j) = values[static_cast<std::size_t>(slots.x)];
        out.points(1, j) = values[static_cast<std::size_t>(slots.y)];
        out.points(2, j) = values[static_cast<std::size_t>(slots.z)];
        if (nnormal == 3) {
          out.normals(0, j) = values[static_cast<std::size_t>(slots.nx)];
          out.normals(1, j) = values[static_cast<std::size_t>(slots.ny)];
          out.normals(2, j) = values[static_cast<std::size_t>(slots.nz)];
        }
        check_vertex(source + ": byte " + std::to_string(start), out.points, out.normals, j, e.count);
      }
    }
  }
  std::size_t rest = pos;
  while (rest < total && (bytes[rest] == '\n' || bytes[rest] == '\r' || bytes[rest] == ' ')) ++rest;
  if (rest < total) {
    throw input_error(at_byte(source, pos, std::to_string(total - pos) +
                                               " bytes after the last element: the header declares fewer elements than "
                                               "the file holds (expected the file to end here)"));
  }
  return out;
}

}  // namespace gpis::inputs::detail
