// Oriented point clouds: PLY / PCD / XYZ parsers and writers, voxel-grid
// downsampling, PCA normals with consistent orientation, and training sets
// (point_cloud.h).
#include "gpis/inputs/point_cloud.h"

#include <Eigen/Eigenvalues>
#include <nanoflann.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <numeric>
#include <queue>
#include <sstream>

#include "byte_io.h"
#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"
#include "ply_format.h"
#include "gpis/gp/read_file.h"

namespace gpis::inputs {
namespace {

using detail::Scalar;

std::string at_byte(const std::string& source, std::size_t offset, const std::string& what) {
  return source + ": byte " + std::to_string(offset) + ": " + what;
}

// Checks one point (column j) where `where` names its line or byte.
void check_point(const std::string& where, PointCloud& cloud, Eigen::Index j) {
  for (int d = 0; d < cloud.dim; ++d) {
    if (!std::isfinite(cloud.points(d, j))) {
      throw input_error(where + ": point " + std::to_string(j) + ": non-finite coordinate (expected finite numbers)");
    }
  }
  if (cloud.has_normals()) {
    const double len = cloud.normals.col(j).norm();
    if (!std::isfinite(len) || len == 0.0) {
      throw input_error(where + ": point " + std::to_string(j) + ": normal " +
                        (std::isfinite(len) ? "of zero length" : "not finite") + " (expected a non-zero normal)");
    }
    cloud.normals.col(j) /= len;
  }
}

bool has_suffix(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && detail::lower(s.substr(s.size() - suffix.size())) == suffix;
}

bool only_whitespace(std::string_view bytes, std::size_t from) {
  for (std::size_t i = from; i < bytes.size(); ++i) {
    if (bytes[i] != '\n' && bytes[i] != '\r' && bytes[i] != ' ') return false;
  }
  return true;
}

}  // namespace

void PointCloud::validate(const std::string& source) const {
  if (dim != 2 && dim != 3) throw input_error(source + ": dimension " + std::to_string(dim) + " (expected 2 or 3)");
  if (points.rows() != dim) throw input_error(source + ": points have " + std::to_string(points.rows()) + " rows (expected " + std::to_string(dim) + ")");
  if (normals.cols() != 0 && (normals.cols() != points.cols() || normals.rows() != dim)) {
    throw input_error(source + ": " + std::to_string(normals.cols()) + " normals for " + std::to_string(points.cols()) + " points");
  }
  for (Eigen::Index j = 0; j < points.cols(); ++j) {
    if (!points.col(j).allFinite()) throw input_error(source + ": point " + std::to_string(j) + ": non-finite coordinate");
    if (has_normals()) {
      const double len = normals.col(j).norm();
      if (!std::isfinite(len) || len == 0.0) throw input_error(source + ": point " + std::to_string(j) + ": normal of zero length or not finite");
    }
  }
}

CloudFormat cloud_format_from_path(const std::string& path) {
  if (has_suffix(path, ".ply")) return CloudFormat::Ply;
  if (has_suffix(path, ".pcd")) return CloudFormat::Pcd;
  for (const char* s : {".xyz", ".csv", ".txt", ".pts"}) {
    if (has_suffix(path, s)) return CloudFormat::Xyz;
  }
  throw usage_error(path + ": unknown point-cloud extension (expected .ply, .pcd, .xyz, .csv, .txt or .pts)");
}

// ---------------------------------------------------------------- PLY
PointCloud parse_ply_cloud(std::string_view bytes, const std::string& source) {
  detail::PlyContents ply = detail::parse_ply(bytes, source, false);
  PointCloud cloud;
  cloud.dim = 3;
  cloud.points = std::move(ply.points);
  cloud.normals = std::move(ply.normals);
  return cloud;
}

std::string ply_cloud_bytes(const PointCloud& cloud, const CloudWriteOptions& options) {
  cloud.validate("ply_cloud_bytes");
  if (cloud.dim != 3) throw usage_error("PLY clouds are 3-D (this one is " + std::to_string(cloud.dim) + "-D; use XYZ)");
  const Scalar type = options.float32 ? Scalar::Float32 : Scalar::Float64;
  const char* format = options.encoding == BinaryEncoding::Ascii ? "ascii"
                       : options.encoding == BinaryEncoding::LittleEndian ? "binary_little_endian"
                                                                           : "binary_big_endian";
  std::string out = "ply\nformat " + std::string(format) + " 1.0\ncomment written by gpis\nelement vertex " +
                    std::to_string(cloud.size()) + "\n";
  const char* names[] = {"x", "y", "z", "nx", "ny", "nz"};
  const int nprop = cloud.has_normals() ? 6 : 3;
  for (int k = 0; k < nprop; ++k) out += "property " + std::string(detail::ply_scalar_name(type)) + " " + names[k] + "\n";
  out += "end_header\n";
  const bool big = options.encoding == BinaryEncoding::BigEndian;
  out.reserve(out.size() + static_cast<std::size_t>(cloud.size() * nprop * (options.float32 ? 4 : 8)));
  for (Eigen::Index j = 0; j < cloud.size(); ++j) {
    for (int k = 0; k < nprop; ++k) {
      const double v = k < 3 ? cloud.points(k, j) : cloud.normals(k - 3, j);
      if (options.encoding == BinaryEncoding::Ascii) {
        out += (k ? " " : "") + (options.float32 ? detail::format_double(static_cast<float>(v)) : detail::format_double(v));
      } else {
        detail::append_scalar(out, v, type, big);
      }
    }
    if (options.encoding == BinaryEncoding::Ascii) out += "\n";
  }
  return out;
}

// ---------------------------------------------------------------- PCD
PointCloud parse_pcd_cloud(std::string_view bytes, const std::string& source) {
  detail::LineCursor cursor(bytes);
  std::string_view line;
  std::vector<std::string> fields;
  std::vector<int> sizes, counts;
  std::vector<char> types;
  long long width = -1, height = -1, points = -1;
  std::string data;
  long data_line = 0, fields_line = 0;
  auto integers = [&](const std::vector<std::string_view>& tok, long ln, std::vector<int>& dst) {
    dst.clear();
    for (std::size_t i = 1; i < tok.size(); ++i) {
      long long v = 0;
      if (!detail::parse_integer(tok[i], &v) || v < 1 || v > 1 << 20) {
        throw input_error(located(source, ln, std::string(tok[0]) + ": '" + std::string(tok[i]) + "' (expected a positive integer)"));
      }
      dst.push_back(static_cast<int>(v));
    }
  };
  auto one_integer = [&](const std::vector<std::string_view>& tok, long ln) {
    long long v = 0;
    if (tok.size() != 2 || !detail::parse_integer(tok[1], &v) || v < 0) {
      throw input_error(located(source, ln, std::string(tok[0]) + " (expected one integer >= 0)"));
    }
    return v;
  };
  while (cursor.next(&line)) {
    const long ln = cursor.line_number();
    const auto tok = detail::split_tokens(line);
    if (tok.empty() || tok[0].front() == '#') continue;
    const std::string key = std::string(tok[0]);
    if (key == "VERSION") continue;
    if (key == "FIELDS" || key == "COLUMNS") {
      fields.clear();
      for (std::size_t i = 1; i < tok.size(); ++i) fields.emplace_back(tok[i]);
      fields_line = ln;
    } else if (key == "SIZE") {
      integers(tok, ln, sizes);
    } else if (key == "COUNT") {
      integers(tok, ln, counts);
    } else if (key == "TYPE") {
      types.clear();
      for (std::size_t i = 1; i < tok.size(); ++i) {
        if (tok[i].size() != 1 || std::string("IUF").find(tok[i][0]) == std::string::npos) {
          throw input_error(located(source, ln, "TYPE '" + std::string(tok[i]) + "' (expected I, U or F)"));
        }
        types.push_back(tok[i][0]);
      }
    } else if (key == "WIDTH") {
      width = one_integer(tok, ln);
    } else if (key == "HEIGHT") {
      height = one_integer(tok, ln);
    } else if (key == "POINTS") {
      points = one_integer(tok, ln);
    } else if (key == "VIEWPOINT") {
      continue;
    } else if (key == "DATA") {
      if (tok.size() != 2) throw input_error(located(source, ln, "expected 'DATA ascii' or 'DATA binary'"));
      data = std::string(tok[1]);
      data_line = ln;
      break;
    } else {
      throw input_error(located(source, ln, "unknown PCD header keyword '" + key + "'"));
    }
  }
  if (data.empty()) throw input_error(located(source, cursor.line_number(), "PCD header without a DATA line"));
  if (data == "binary_compressed") {
    throw input_error(located(source, data_line, "DATA binary_compressed (LZF) is not supported (expected ascii or binary; "
                                                 "convert with pcl_convert_pcd_ascii_binary)"));
  }
  if (data != "ascii" && data != "binary") {
    throw input_error(located(source, data_line, "DATA '" + data + "' (expected ascii or binary)"));
  }
  if (fields.empty()) throw input_error(located(source, data_line, "PCD header without FIELDS"));
  const std::size_t nf = fields.size();
  if (counts.empty()) counts.assign(nf, 1);
  if (sizes.size() != nf || types.size() != nf || counts.size() != nf) {
    throw input_error(located(source, fields_line, std::to_string(nf) + " FIELDS but " + std::to_string(sizes.size()) +
                                                       " SIZE, " + std::to_string(types.size()) + " TYPE and " +
                                                       std::to_string(counts.size()) + " COUNT entries (expected one each)"));
  }
  if (width < 0 && points < 0) throw input_error(located(source, data_line, "PCD header without WIDTH or POINTS"));
  if (height < 0) height = 1;
  decltype(width) area = 0;  // WIDTH x HEIGHT, when both are given
  if (width >= 0 && __builtin_mul_overflow(width, height, &area))
    throw input_error(located(source, data_line, "WIDTH " + std::to_string(width) + " x HEIGHT " + std::to_string(height) +
                                                     " is too large"));
  if (points < 0) points = area;
  if (width >= 0 && area != points) {
    throw input_error(located(source, data_line, "POINTS " + std::to_string(points) + " but WIDTH x HEIGHT = " +
                                                     std::to_string(area) + " (expected them equal)"));
  }
  // Column (in values) and scalar type of each field's first component.
  std::vector<Scalar> scalar(nf);
  std::vector<std::size_t> first(nf), byte_offset(nf);
  std::size_t nvalues = 0, stride = 0;
  for (std::size_t f = 0; f < nf; ++f) {
    const int s = sizes[f];
    const char t = types[f];
    const bool ok = (t == 'F' && (s == 4 || s == 8)) || ((t == 'I' || t == 'U') && (s == 1 || s == 2 || s == 4 || s == 8));
    if (!ok) throw input_error(located(source, fields_line, "field '" + fields[f] + "': TYPE " + t + " SIZE " + std::to_string(s) + " is not supported"));
    scalar[f] = t == 'F' ? (s == 4 ? Scalar::Float32 : Scalar::Float64)
              : t == 'I' ? (s == 1 ? Scalar::Int8 : s == 2 ? Scalar::Int16 : s == 4 ? Scalar::Int32 : Scalar::Float64)
                         : (s == 1 ? Scalar::UInt8 : s == 2 ? Scalar::UInt16 : s == 4 ? Scalar::UInt32 : Scalar::Float64);
    first[f] = nvalues;
    byte_offset[f] = stride;
    nvalues += static_cast<std::size_t>(counts[f]);
    stride += static_cast<std::size_t>(counts[f] * s);
  }
  auto find = [&](const char* name) -> int {
    for (std::size_t f = 0; f < nf; ++f) {
      if (fields[f] == name) {
        if (counts[f] != 1) throw input_error(located(source, fields_line, std::string("field '") + name + "' has COUNT != 1"));
        return static_cast<int>(f);
      }
    }
    return -1;
  };
  const int fx = find("x"), fy = find("y"), fz = find("z");
  const int fnx = find("normal_x"), fny = find("normal_y"), fnz = find("normal_z");
  if (fx < 0 || fy < 0 || fz < 0) throw input_error(located(source, fields_line, "FIELDS without x, y and z"));
  const int nn = (fnx >= 0) + (fny >= 0) + (fnz >= 0);
  if (nn != 0 && nn != 3) throw input_error(located(source, fields_line, "FIELDS with only some of normal_x, normal_y, normal_z"));
  const std::array<int, 6> want = {fx, fy, fz, fnx, fny, fnz};

  PointCloud cloud;
  cloud.dim = 3;
  const auto n = static_cast<Eigen::Index>(std::min<long long>(points, static_cast<long long>(bytes.size())));
  const std::size_t body = cursor.offset();
  if (data == "binary") {
    // 8-byte integers have no Scalar; the x/y/z/normal fields must be float anyway.
    for (int f : want) {
      if (f >= 0 && types[static_cast<std::size_t>(f)] != 'F') {
        throw input_error(located(source, fields_line, "field '" + fields[static_cast<std::size_t>(f)] + "' is not floating point"));
      }
    }
    const std::size_t need = static_cast<std::size_t>(points) * stride;
    if (stride > 0 && static_cast<unsigned long long>(points) > (bytes.size() - body) / stride) {
      const std::size_t complete = (bytes.size() - body) / stride;
      throw input_error(at_byte(source, body + complete * stride,
                                "truncated binary PCD: point " + std::to_string(complete) + " of " + std::to_string(points) +
                                    " declared by the header needs " + std::to_string(stride) + " bytes, " +
                                    std::to_string(bytes.size() - body - complete * stride) + " left"));
    }
    if (!only_whitespace(bytes, body + need)) {
      throw input_error(at_byte(source, body + need, std::to_string(bytes.size() - body - need) +
                                                         " bytes after the last point: the header declares fewer points "
                                                         "than the file holds (expected the file to end here)"));
    }
    cloud.points.resize(3, n);
    cloud.normals.resize(3, nn == 3 ? n : 0);
    for (Eigen::Index j = 0; j < n; ++j) {
      const char* rec = bytes.data() + body + static_cast<std::size_t>(j) * stride;
      for (int k = 0; k < 3; ++k) {
        const auto f = static_cast<std::size_t>(want[static_cast<std::size_t>(k)]);
        cloud.points(k, j) = detail::read_scalar(rec + byte_offset[f], scalar[f], false);
      }
      if (nn == 3) {
        for (int k = 0; k < 3; ++k) {
          const auto f = static_cast<std::size_t>(want[static_cast<std::size_t>(k + 3)]);
          cloud.normals(k, j) = detail::read_scalar(rec + byte_offset[f], scalar[f], false);
        }
      }
      check_point(source + ": byte " + std::to_string(body + static_cast<std::size_t>(j) * stride), cloud, j);
    }
    return cloud;
  }
  cloud.points.resize(3, n);
  cloud.normals.resize(3, nn == 3 ? n : 0);
  Eigen::Index j = 0;
  while (cursor.next(&line)) {
    const long ln = cursor.line_number();
    const auto tok = detail::split_tokens(line);
    if (tok.empty()) continue;
    if (j >= points) {
      throw input_error(located(source, ln, "more points than the header's POINTS " + std::to_string(points) + " (expected the file to end)"));
    }
    if (tok.size() != nvalues) {
      throw input_error(located(source, ln, std::to_string(tok.size()) + " values (expected " + std::to_string(nvalues) + ", one per FIELDS x COUNT)"));
    }
    for (int k = 0; k < 6; ++k) {
      const int f = want[static_cast<std::size_t>(k)];
      if (f < 0) continue;
      double v = 0.0;
      const auto& t = tok[first[static_cast<std::size_t>(f)]];
      if (!detail::parse_number(t, &v)) throw input_error(located(source, ln, "'" + std::string(t) + "' is not a number"));
      if (k < 3) cloud.points(k, j) = v;
      else cloud.normals(k - 3, j) = v;
    }
    check_point(source + ":" + std::to_string(ln), cloud, j);
    ++j;
  }
  if (j != points) {
    throw input_error(located(source, cursor.line_number(), "file ends after " + std::to_string(j) + " points (the header declares POINTS " +
                                                                std::to_string(points) + ")"));
  }
  return cloud;
}

std::string pcd_cloud_bytes(const PointCloud& cloud, const CloudWriteOptions& options) {
  cloud.validate("pcd_cloud_bytes");
  if (cloud.dim != 3) throw usage_error("PCD clouds are 3-D (this one is " + std::to_string(cloud.dim) + "-D; use XYZ)");
  const bool ascii = options.encoding == BinaryEncoding::Ascii;
  const int nprop = cloud.has_normals() ? 6 : 3;
  const char* size = options.float32 ? "4" : "8";
  std::string out = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z";
  if (cloud.has_normals()) out += " normal_x normal_y normal_z";
  out += "\nSIZE";
  for (int k = 0; k < nprop; ++k) out += std::string(" ") + size;
  out += "\nTYPE";
  for (int k = 0; k < nprop; ++k) out += " F";
  out += "\nCOUNT";
  for (int k = 0; k < nprop; ++k) out += " 1";
  out += "\nWIDTH " + std::to_string(cloud.size()) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
         std::to_string(cloud.size()) + "\nDATA " + (ascii ? "ascii" : "binary") + "\n";
  const Scalar type = options.float32 ? Scalar::Float32 : Scalar::Float64;
  for (Eigen::Index j = 0; j < cloud.size(); ++j) {
    for (int k = 0; k < nprop; ++k) {
      const double v = k < 3 ? cloud.points(k, j) : cloud.normals(k - 3, j);
      if (ascii) out += (k ? " " : "") + (options.float32 ? detail::format_double(static_cast<float>(v)) : detail::format_double(v));
      else detail::append_scalar(out, v, type, false);
    }
    if (ascii) out += "\n";
  }
  return out;
}

// ---------------------------------------------------------------- XYZ / CSV
PointCloud parse_xyz_cloud(std::string_view bytes, const std::string& source) {
  detail::LineCursor cursor(bytes);
  std::string_view line;
  // Column of x, y, z, nx, ny, nz (-1: absent) and the number of columns.
  std::array<int, 6> col = {-1, -1, -1, -1, -1, -1};
  std::size_t ncol = 0;
  int dim = 0;
  bool normals = false, layout = false;
  std::vector<double> xs;  // dim (+dim) values per point, appended
  long long npoints = 0;
  while (cursor.next(&line)) {
    const long ln = cursor.line_number();
    std::string_view content = line;
    const auto hash = content.find('#');
    if (hash != std::string_view::npos) content = content.substr(0, hash);
    const auto tok = detail::split_tokens(content, true);
    if (tok.empty()) continue;
    if (!layout) {
      layout = true;
      double v = 0.0;
      bool numeric = true;
      for (const auto& t : tok) numeric = numeric && detail::parse_number(t, &v);
      ncol = tok.size();
      if (!numeric) {  // a header naming the columns
        for (std::size_t c = 0; c < tok.size(); ++c) {
          const std::string name = detail::lower(tok[c]);
          const char* names[6][2] = {{"x", "x"}, {"y", "y"}, {"z", "z"}, {"nx", "normal_x"}, {"ny", "normal_y"}, {"nz", "normal_z"}};
          for (int k = 0; k < 6; ++k) {
            if (name == names[k][0] || name == names[k][1]) {
              if (col[static_cast<std::size_t>(k)] >= 0) throw input_error(located(source, ln, "column '" + name + "' appears twice"));
              col[static_cast<std::size_t>(k)] = static_cast<int>(c);
            }
          }
        }
        if (col[0] < 0 || col[1] < 0) throw input_error(located(source, ln, "header without x and y columns (expected x, y[, z][, nx, ny[, nz]])"));
        dim = col[2] >= 0 ? 3 : 2;
        const int nn = (col[3] >= 0) + (col[4] >= 0) + (dim == 3 ? (col[5] >= 0) : 0);
        if (nn != 0 && nn != dim) throw input_error(located(source, ln, "header with only some normal columns (expected all of nx, ny" + std::string(dim == 3 ? ", nz)" : ")")));
        normals = nn == dim;
        continue;
      }
      if (ncol != 3 && ncol != 6) {
        throw input_error(located(source, ln, std::to_string(ncol) + " columns (expected 3: x y z, or 6: x y z nx ny nz, or a header line naming the columns)"));
      }
      dim = 3;
      normals = ncol == 6;
      for (int k = 0; k < static_cast<int>(ncol); ++k) col[static_cast<std::size_t>(k)] = k;
    }
    if (tok.size() != ncol) {
      throw input_error(located(source, ln, std::to_string(tok.size()) + " columns (expected " + std::to_string(ncol) + ")"));
    }
    const int nk = normals ? 2 * dim : dim;
    double vals[6];
    for (int k = 0; k < nk; ++k) {
      const int kk = k < dim ? k : 3 + (k - dim);
      const auto& t = tok[static_cast<std::size_t>(col[static_cast<std::size_t>(kk)])];
      if (!detail::parse_number(t, &vals[k])) throw input_error(located(source, ln, "'" + std::string(t) + "' is not a number"));
    }
    for (int k = 0; k < dim; ++k) {
      if (!std::isfinite(vals[k])) throw input_error(located(source, ln, "point " + std::to_string(npoints) + ": non-finite coordinate (expected finite numbers)"));
    }
    if (normals) {
      double len2 = 0.0;
      for (int k = dim; k < 2 * dim; ++k) len2 += vals[k] * vals[k];
      if (!std::isfinite(len2) || len2 == 0.0) {
        throw input_error(located(source, ln, "point " + std::to_string(npoints) + ": normal " +
                                                  (std::isfinite(len2) ? "of zero length" : "not finite") + " (expected a non-zero normal)"));
      }
    }
    xs.insert(xs.end(), vals, vals + nk);
    ++npoints;
  }
  // A header and no rows is no points too (and Eigen must not block-slice a Map of an empty vector's null data).
  if (!layout || npoints == 0) throw input_error(located(source, 0, "no points (expected lines of x y z [nx ny nz])"));
  PointCloud cloud;
  cloud.dim = dim;
  const int nk = normals ? 2 * dim : dim;
  const Eigen::Map<const Eigen::MatrixXd> all(xs.data(), nk, static_cast<Eigen::Index>(npoints));
  cloud.points = all.topRows(dim);
  if (normals) {
    cloud.normals = all.bottomRows(dim);
    cloud.normals.colwise().normalize();
  } else {
    cloud.normals.resize(dim, 0);
  }
  return cloud;
}

std::string xyz_cloud_bytes(const PointCloud& cloud) {
  cloud.validate("xyz_cloud_bytes");
  std::string out;
  if (cloud.dim == 2) out = cloud.has_normals() ? "x y nx ny\n" : "x y\n";
  for (Eigen::Index j = 0; j < cloud.size(); ++j) {
    for (int d = 0; d < cloud.dim; ++d) out += (d ? " " : "") + detail::format_double(cloud.points(d, j));
    if (cloud.has_normals()) {
      for (int d = 0; d < cloud.dim; ++d) out += " " + detail::format_double(cloud.normals(d, j));
    }
    out += "\n";
  }
  return out;
}

PointCloud read_point_cloud(const std::string& path) {
  const CloudFormat format = cloud_format_from_path(path);
  const std::string bytes = gp::read_file(path);
  switch (format) {
    case CloudFormat::Ply: return parse_ply_cloud(bytes, path);
    case CloudFormat::Pcd: return parse_pcd_cloud(bytes, path);
    case CloudFormat::Xyz: return parse_xyz_cloud(bytes, path);
  }
  return {};
}

void write_point_cloud(const std::string& path, const PointCloud& cloud, const CloudWriteOptions& options) {
  const CloudFormat format = cloud_format_from_path(path);
  const std::string bytes = format == CloudFormat::Ply   ? ply_cloud_bytes(cloud, options)
                            : format == CloudFormat::Pcd ? pcd_cloud_bytes(cloud, options)
                                                         : xyz_cloud_bytes(cloud);
  gp::write_file_atomically(path, bytes);
}

// ---------------------------------------------------------------- downsampling
PointCloud voxel_downsample(const PointCloud& cloud, double voxel_size) {
  if (!(voxel_size > 0.0) || !std::isfinite(voxel_size)) {
    throw usage_error("voxel size " + std::to_string(voxel_size) + " (expected a finite number > 0)");
  }
  const int dim = cloud.dim;
  const Eigen::Index n = cloud.size();
  struct Key {
    std::array<long long, 3> k;
    Eigen::Index index;
  };
  std::vector<Key> keys(static_cast<std::size_t>(n));
  const double inv = 1.0 / voxel_size;
  for (Eigen::Index j = 0; j < n; ++j) {
    Key& key = keys[static_cast<std::size_t>(j)];
    key.k = {0, 0, 0};
    for (int d = 0; d < dim; ++d) {
      const double c = std::floor(cloud.points(d, j) * inv);
      if (std::abs(c) > 4e18) throw input_error("voxel_downsample: point " + std::to_string(j) + " is too far from the origin for voxel size " + std::to_string(voxel_size));
      key.k[static_cast<std::size_t>(d)] = static_cast<long long>(c);
    }
    key.index = j;
  }
  std::sort(keys.begin(), keys.end(), [](const Key& a, const Key& b) { return a.k != b.k ? a.k < b.k : a.index < b.index; });
  PointCloud out;
  out.dim = dim;
  std::size_t voxels = 0;
  for (std::size_t i = 0; i < keys.size(); ++i) voxels += (i == 0 || keys[i].k != keys[i - 1].k);
  out.points.resize(dim, static_cast<Eigen::Index>(voxels));
  out.normals.resize(dim, cloud.has_normals() ? static_cast<Eigen::Index>(voxels) : 0);
  Eigen::Index v = -1;
  Eigen::Index count = 0;
  Eigen::Index first = 0;
  auto finish = [&]() {
    if (v < 0) return;
    out.points.col(v) /= static_cast<double>(count);
    if (cloud.has_normals()) {
      const double len = out.normals.col(v).norm();
      if (len > 1e-12) out.normals.col(v) /= len;
      else out.normals.col(v) = cloud.normals.col(first);
    }
  };
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const Eigen::Index j = keys[i].index;
    if (i == 0 || keys[i].k != keys[i - 1].k) {
      finish();
      ++v;
      count = 0;
      first = j;
      out.points.col(v).setZero();
      if (cloud.has_normals()) out.normals.col(v).setZero();
    }
    out.points.col(v) += cloud.points.col(j);
    if (cloud.has_normals()) out.normals.col(v) += cloud.normals.col(j);
    ++count;
  }
  finish();
  return out;
}

// ---------------------------------------------------------------- normals
Eigen::MatrixXd estimate_normals(const Eigen::MatrixXd& points, const NormalEstimationOptions& options,
                                 NormalEstimationReport* report) {
  const auto dim = static_cast<int>(points.rows());
  const Eigen::Index n = points.cols();
  if (dim != 2 && dim != 3) throw usage_error("estimate_normals: dimension " + std::to_string(dim) + " (expected 2 or 3)");
  if (options.neighbours < dim) {
    throw usage_error("normal estimation: " + std::to_string(options.neighbours) + " neighbours (expected at least " + std::to_string(dim) + ")");
  }
  if (n < options.neighbours) {
    throw input_error("normal estimation: " + std::to_string(n) + " points, fewer than the " +
                      std::to_string(options.neighbours) + " neighbours a PCA normal needs");
  }
  const bool by_view = options.orientation == NormalEstimationOptions::Orientation::Viewpoint;
  if (by_view && options.viewpoint.size() != dim) {
    throw usage_error("normal orientation towards a viewpoint needs a " + std::to_string(dim) + "-D viewpoint");
  }
  const Eigen::MatrixXd rows = points.transpose();
  using Tree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixXd>;
  const Tree tree(dim, std::cref(rows), 10);
  const auto k = static_cast<std::size_t>(options.neighbours);
  std::vector<Eigen::Index> neighbours(static_cast<std::size_t>(n) * k);
  std::vector<double> dist2(k);
  Eigen::MatrixXd normals(dim, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    Eigen::Index* nb = neighbours.data() + static_cast<std::size_t>(j) * k;
    const Eigen::VectorXd p = points.col(j);
    tree.query(p.data(), k, nb, dist2.data());
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(dim);
    for (std::size_t q = 0; q < k; ++q) mean += points.col(nb[q]);
    mean /= static_cast<double>(k);
    Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(dim, dim);
    for (std::size_t q = 0; q < k; ++q) {
      const Eigen::VectorXd d = points.col(nb[q]) - mean;
      cov.noalias() += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
    normals.col(j) = eig.eigenvectors().col(0);  // smallest eigenvalue first
  }
  NormalEstimationReport r;
  if (by_view) {
    for (Eigen::Index j = 0; j < n; ++j) {
      if (normals.col(j).dot(options.viewpoint - points.col(j)) < 0.0) {
        normals.col(j) = -normals.col(j);
        ++r.flipped;
      }
    }
  } else {
    // Hoppe et al.: Prim's minimum spanning tree on the symmetrised kNN graph,
    // weight 1 - |n_i . n_j|, flipping each new normal to agree with its parent.
    std::vector<std::vector<Eigen::Index>> adjacency(static_cast<std::size_t>(n));
    for (Eigen::Index j = 0; j < n; ++j) {
      for (std::size_t q = 0; q < k; ++q) {
        const Eigen::Index i = neighbours[static_cast<std::size_t>(j) * k + q];
        if (i == j) continue;
        adjacency[static_cast<std::size_t>(j)].push_back(i);
        adjacency[static_cast<std::size_t>(i)].push_back(j);
      }
    }
    std::vector<char> done(static_cast<std::size_t>(n), 0);
    using Item = std::tuple<double, Eigen::Index, Eigen::Index>;  // weight, node, parent
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
    // Seeds in order of decreasing last coordinate: a component's highest point
    // has an outward normal with a positive last component on a closed surface.
    std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
    std::iota(order.begin(), order.end(), Eigen::Index{0});
    std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
      return points(dim - 1, a) != points(dim - 1, b) ? points(dim - 1, a) > points(dim - 1, b) : a < b;
    });
    for (const Eigen::Index seed : order) {
      if (done[static_cast<std::size_t>(seed)]) continue;
      ++r.components;
      if (normals(dim - 1, seed) < 0.0) {
        normals.col(seed) = -normals.col(seed);
        ++r.flipped;
      }
      heap.emplace(0.0, seed, seed);
      while (!heap.empty()) {
        const auto [w, node, parent] = heap.top();
        heap.pop();
        (void)w;
        if (done[static_cast<std::size_t>(node)]) continue;
        done[static_cast<std::size_t>(node)] = 1;
        if (node != parent && normals.col(node).dot(normals.col(parent)) < 0.0) {
          normals.col(node) = -normals.col(node);
          ++r.flipped;
        }
        for (const Eigen::Index next : adjacency[static_cast<std::size_t>(node)]) {
          if (done[static_cast<std::size_t>(next)]) continue;
          heap.emplace(1.0 - std::abs(normals.col(node).dot(normals.col(next))), next, node);
        }
      }
    }
  }
  if (report != nullptr) *report = r;
  return normals;
}

// ---------------------------------------------------------------- training sets
std::string CloudTrainingReport::summary() const {
  std::ostringstream s;
  s << input_points << " points; ";
  if (voxel_size > 0.0) s << "voxel-grid downsampling at " << voxel_size << " -> " << used_points << " points; ";
  else s << "every point kept (no downsampling); ";
  if (normals_estimated) {
    s << "normals estimated (PCA, " << (estimation.components > 0 ? std::to_string(estimation.components) + " spanning-tree component(s)" : "turned towards the viewpoint")
      << ", " << estimation.flipped << " flipped); ";
  }
  if (offset > 0.0) {
    s << "off-surface points at +-" << offset << " along the normals (" << offsets_shrunk << " shrunk, " << offsets_dropped << " dropped)";
  } else {
    s << "no off-surface points";
  }
  return s.str();
}

gp::TrainingData cloud_to_training(const PointCloud& input, const CloudTrainingOptions& options,
                                   CloudTrainingReport* report) {
  input.validate("point cloud");
  if (input.size() == 0) throw input_error("point cloud: no points");
  if (options.voxel_size < 0.0 || !std::isfinite(options.voxel_size)) {
    throw usage_error("voxel size " + std::to_string(options.voxel_size) + " (expected 0 to keep every point, or > 0)");
  }
  using Use = CloudTrainingOptions::NormalUse;
  CloudTrainingReport r;
  r.input_points = input.size();
  PointCloud cloud = options.voxel_size > 0.0 ? voxel_downsample(input, options.voxel_size) : input;
  r.voxel_size = options.voxel_size;
  r.used_points = cloud.size();
  const int dim = cloud.dim;
  const Eigen::Index n = cloud.size();
  if (options.normal_use != Use::SurfaceOnly && !cloud.has_normals()) {
    if (!options.estimate_missing_normals) {
      throw input_error("point cloud has no normals (expected normals, or normal estimation switched on)");
    }
    cloud.normals = estimate_normals(cloud.points, options.estimation, &r.estimation);
    r.normals_estimated = true;
  }
  const double diagonal = (cloud.points.rowwise().maxCoeff() - cloud.points.rowwise().minCoeff()).norm();
  const double scale = diagonal > 0.0 ? diagonal : 1.0;
  const double sigma_surface = options.surface_noise_std > 0.0 ? options.surface_noise_std : 1e-3 * scale;
  const double sigma_offset = options.offset_noise_std > 0.0 ? options.offset_noise_std : sigma_surface;

  gp::TrainingData data;
  data.dim = dim;
  data.grad_X.resize(dim, 0);
  data.grad.resize(dim, 0);
  data.grad_noise_var.resize(0);
  if (options.normal_use != Use::OffSurface) {
    data.X = cloud.points;
    data.y = Eigen::VectorXd::Zero(n);
    data.noise_var = Eigen::VectorXd::Constant(n, sigma_surface * sigma_surface);
    if (options.normal_use == Use::Gradients) {
      if (!(options.gradient_noise_std > 0.0)) throw usage_error("gradient noise std must be > 0");
      data.grad_X = cloud.points;
      data.grad = cloud.normals;
      data.grad_noise_var = Eigen::VectorXd::Constant(n, options.gradient_noise_std * options.gradient_noise_std);
    }
  } else {
    const double eps = options.offset > 0.0 ? options.offset : 1e-2 * scale;
    r.offset = eps;
    const Eigen::MatrixXd rows = cloud.points.transpose();
    using Tree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixXd>;
    const Tree tree(dim, std::cref(rows), 10);
    std::vector<double> outside, inside;  // dim coordinates, then the value, per point
    outside.reserve(static_cast<std::size_t>(n) * static_cast<std::size_t>(dim + 1));
    inside.reserve(outside.capacity());
    Eigen::VectorXd q(dim);
    for (Eigen::Index j = 0; j < n; ++j) {
      bool shrunk = false;
      for (const int sign : {1, -1}) {
        double e = eps;
        bool ok = false;
        for (int attempt = 0; attempt <= 8; ++attempt, e *= 0.5) {
          q = cloud.points.col(j) + sign * e * cloud.normals.col(j);
          Eigen::Index nearest = 0;
          double d2 = 0.0;
          tree.query(q.data(), 1, &nearest, &d2);
          // Carr et al.: p must be the nearest surface point of p + eps n.
          if (nearest == j || std::sqrt(d2) >= e * (1.0 - 1e-9)) {
            ok = true;
            break;
          }
          shrunk = true;
        }
        if (!ok) {
          ++r.offsets_dropped;
          continue;
        }
        auto& dst = sign > 0 ? outside : inside;
        dst.insert(dst.end(), q.data(), q.data() + dim);
        dst.push_back(sign * e);
      }
      r.offsets_shrunk += shrunk;
    }
    const auto no = static_cast<Eigen::Index>(outside.size()) / (dim + 1);
    const auto ni = static_cast<Eigen::Index>(inside.size()) / (dim + 1);
    data.X.resize(dim, n + no + ni);
    data.y.resize(n + no + ni);
    data.noise_var.resize(n + no + ni);
    data.X.leftCols(n) = cloud.points;
    data.y.head(n).setZero();
    data.noise_var.head(n).setConstant(sigma_surface * sigma_surface);
    Eigen::Index c = n;
    for (const auto* side : {&outside, &inside}) {
      const auto m = static_cast<Eigen::Index>(side->size()) / (dim + 1);
      const Eigen::Map<const Eigen::MatrixXd> block(side->data(), dim + 1, m);
      data.X.middleCols(c, m) = block.topRows(dim);
      data.y.segment(c, m) = block.row(dim).transpose();
      data.noise_var.segment(c, m).setConstant(sigma_offset * sigma_offset);
      c += m;
    }
  }
  data.validate("training set from a point cloud");
  if (report != nullptr) *report = r;
  return data;
}

}  // namespace gpis::inputs
