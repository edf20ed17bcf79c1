// SDF/TSDF grids: text and .npy readers and writers, grid -> training set (grid_io.h).
#include "gpis/inputs/grid_io.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <vector>

#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the .npy reader assumes a little-endian host"
#endif

namespace gpis::inputs {
namespace {

std::string number_text(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

std::string shape_text(const std::vector<long long>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + (shape.size() == 1 ? ",)" : ")");
}

// Node counts of a grid -> number of values, with an overflow guard.
long long checked_count(const std::vector<long long>& n, const std::string& where) {
  long long total = 1;
  for (long long v : n) {
    if (v < 1) throw input_error(where + ": a grid dimension is " + std::to_string(v) + " (expected >= 1)");
    if (total > (1LL << 40) / v) throw input_error(where + ": grid of " + shape_text(n) + " nodes is too large");
    total *= v;
  }
  return total;
}

std::string read_whole_file(const std::string& path) {
  errno = 0;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw input_error(located(path, 0, std::string("cannot open: ") + (errno ? std::strerror(errno) : "unknown") +
                                           " (expected a readable file)"));
  }
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw input_error(located(path, 0, "read error"));
  return bytes;
}

bool parse_double(const std::string& token, double& out) {
  if (token.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtod(token.c_str(), &end);
  return end == token.c_str() + token.size();
}

bool parse_int(const std::string& token, long long& out) {
  if (token.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtoll(token.c_str(), &end, 10);
  return errno == 0 && end == token.c_str() + token.size();
}

}  // namespace

// ---------------------------------------------------------------- Grid

Eigen::Index Grid::num_cells() const {
  if (size.size() == 0) return 0;
  Eigen::Index n = 1;
  for (Eigen::Index d = 0; d < size.size(); ++d) n *= size(d);
  return n;
}

Eigen::VectorXi Grid::cell_index(Eigen::Index linear) const {
  Eigen::VectorXi index(dim);
  for (int d = 0; d < dim; ++d) {
    index(d) = static_cast<int>(linear % size(d));
    linear /= size(d);
  }
  return index;
}

Eigen::VectorXd Grid::point(Eigen::Index linear) const {
  return origin + spacing.cwiseProduct(cell_index(linear).cast<double>());
}

Eigen::MatrixXd Grid::points() const {
  Eigen::MatrixXd P(dim, num_cells());
  for (Eigen::Index j = 0; j < num_cells(); ++j) P.col(j) = point(j);
  return P;
}

void Grid::validate(const std::string& source) const {
  if (dim != 2 && dim != 3) throw input_error(source + ": grid dimension " + std::to_string(dim) + " (expected 2 or 3)");
  if (size.size() != dim || origin.size() != dim || spacing.size() != dim) {
    throw input_error(source + ": size, origin and spacing must each have " + std::to_string(dim) + " entries");
  }
  std::vector<long long> n(size.data(), size.data() + dim);
  const long long count = checked_count(n, source);
  if (values.size() != count) {
    throw input_error(source + ": " + std::to_string(values.size()) + " values for a grid of " + shape_text(n) +
                      " nodes (expected " + std::to_string(count) + ")");
  }
  if (!origin.allFinite()) throw input_error(source + ": origin is not finite");
  for (int d = 0; d < dim; ++d) {
    if (!(spacing(d) > 0.0) || !std::isfinite(spacing(d))) {
      throw input_error(source + ": spacing " + number_text(spacing(d)) + " (expected a finite spacing > 0)");
    }
  }
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values(i))) {
      throw input_error(source + ": value " + std::to_string(i) + " is not finite (" + number_text(values(i)) +
                        "; expected a finite number)");
    }
  }
}

Grid make_grid(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, int resolution) {
  if (lower.size() != upper.size() || (lower.size() != 2 && lower.size() != 3)) {
    throw usage_error("make_grid: lower and upper must both have 2 or 3 entries");
  }
  if (resolution < 2) throw usage_error("grid resolution " + std::to_string(resolution) + " (expected >= 2)");
  if (!((upper - lower).array() > 0.0).all()) throw usage_error("make_grid: upper must exceed lower on every axis");
  Grid g;
  g.dim = static_cast<int>(lower.size());
  g.size = Eigen::VectorXi::Constant(g.dim, resolution);
  g.origin = lower;
  g.spacing = (upper - lower) / (resolution - 1);
  std::vector<long long> n(static_cast<std::size_t>(g.dim), resolution);
  g.values = Eigen::VectorXd::Zero(checked_count(n, "make_grid"));
  return g;
}

// ---------------------------------------------------------------- text grid

Grid read_text_grid(const std::string& path) {
  const std::string text = read_whole_file(path);
  std::istringstream in(text);
  std::string raw;
  long line_no = 0;
  bool have_magic = false, in_values = false;
  Grid g;
  g.dim = 0;
  std::vector<long long> size;
  std::vector<double> origin, spacing;
  long size_line = 0;
  long long expected = 0, have = 0;
  std::vector<double> values;
  long last_value_line = 0;

  auto fail = [&](long line, const std::string& what) { return input_error(located(path, line, what)); };

  while (std::getline(in, raw)) {
    ++line_no;
    const std::size_t hash = raw.find('#');
    if (hash != std::string::npos) raw.erase(hash);
    std::istringstream words(raw);
    std::vector<std::string> tok{std::istream_iterator<std::string>(words), std::istream_iterator<std::string>()};
    if (tok.empty()) continue;
    if (in_values) {
      for (const std::string& t : tok) {
        double v = 0.0;
        if (!parse_double(t, v)) throw fail(line_no, "'" + t + "' is not a number (expected a grid value)");
        if (!std::isfinite(v)) throw fail(line_no, "value '" + t + "' is not finite (expected a finite number)");
        if (have == expected) {
          throw fail(line_no, "more values than the header's size " + shape_text(size) + " = " +
                                  std::to_string(expected) + " (dimensions do not match the values)");
        }
        values.push_back(v);
        ++have;
        last_value_line = line_no;
      }
      continue;
    }
    if (!have_magic) {
      if (tok[0] != "gpis-grid") throw fail(line_no, "'" + tok[0] + "' (expected the first line 'gpis-grid 1')");
      if (tok.size() != 2 || tok[1] != "1") throw fail(line_no, "unsupported grid format version (expected 'gpis-grid 1')");
      have_magic = true;
      continue;
    }
    const std::string& key = tok[0];
    if ((key == "dim" && g.dim != 0) || (key == "size" && !size.empty()) ||
        (key == "origin" && !origin.empty()) || (key == "spacing" && !spacing.empty())) {
      throw fail(line_no, "'" + key + "' given twice (expected each header key once)");
    }
    if (key == "dim") {
      long long d = 0;
      if (tok.size() != 2 || !parse_int(tok[1], d) || (d != 2 && d != 3)) {
        throw fail(line_no, "bad 'dim' line (expected 'dim 2' or 'dim 3')");
      }
      g.dim = static_cast<int>(d);
    } else if (key == "size" || key == "origin" || key == "spacing") {
      if (g.dim == 0) throw fail(line_no, "'" + key + "' before 'dim' (expected 'dim 2' or 'dim 3' first)");
      if (tok.size() != static_cast<std::size_t>(g.dim) + 1) {
        throw fail(line_no, "'" + key + "' has " + std::to_string(tok.size() - 1) + " numbers (expected " +
                                std::to_string(g.dim) + ")");
      }
      for (std::size_t i = 1; i < tok.size(); ++i) {
        if (key == "size") {
          long long n = 0;
          if (!parse_int(tok[i], n) || n < 1) throw fail(line_no, "size '" + tok[i] + "' (expected an integer >= 1)");
          size.push_back(n);
          size_line = line_no;
        } else {
          double v = 0.0;
          if (!parse_double(tok[i], v) || !std::isfinite(v)) {
            throw fail(line_no, key + " '" + tok[i] + "' (expected a finite number)");
          }
          if (key == "spacing" && !(v > 0.0)) throw fail(line_no, "spacing '" + tok[i] + "' (expected > 0)");
          (key == "origin" ? origin : spacing).push_back(v);
        }
      }
    } else if (key == "values") {
      if (tok.size() != 1) throw fail(line_no, "values on the 'values' line (expected them on the lines after it)");
      if (g.dim == 0) throw fail(line_no, "'values' before 'dim' (expected dim and size in the header)");
      if (size.empty()) throw fail(line_no, "'values' before 'size' (expected 'size nx ny[ nz]' in the header)");
      expected = checked_count(size, located(path, size_line, "size"));
      // Each value takes at least two characters: never reserve more than the file can hold.
      values.reserve(std::min(static_cast<std::size_t>(expected), text.size() / 2 + 1));
      in_values = true;
    } else {
      throw fail(line_no, "unknown header key '" + key + "' (expected dim, size, origin, spacing or values)");
    }
  }
  if (!have_magic) throw fail(0, "empty file (expected a 'gpis-grid 1' header)");
  if (!in_values) throw fail(line_no, "file ends in the header (expected a 'values' line)");
  if (have < expected) {
    throw fail(last_value_line > 0 ? last_value_line : line_no,
               "file ends after " + std::to_string(have) + " of " + std::to_string(expected) +
                   " values (truncated file, or the size " + shape_text(size) + " does not match the values)");
  }
  g.size.resize(g.dim);
  for (int d = 0; d < g.dim; ++d) g.size(d) = static_cast<int>(size[static_cast<std::size_t>(d)]);
  g.origin = origin.empty() ? Eigen::VectorXd::Ones(g.dim) : Eigen::Map<Eigen::VectorXd>(origin.data(), g.dim).eval();
  g.spacing =
      spacing.empty() ? Eigen::VectorXd::Ones(g.dim) : Eigen::Map<Eigen::VectorXd>(spacing.data(), g.dim).eval();
  g.values = Eigen::Map<Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
  g.validate(path);
  return g;
}

void write_text_grid(const std::string& path, const Grid& grid) {
  grid.validate("write_text_grid(" + path + ")");
  gp::AtomicFile file(path);
  std::ostream& out = file.stream();
  out.precision(17);
  out << "gpis-grid 1\n# signed distance grid, x fastest: index = i + nx*(j + ny*k)\ndim " << grid.dim << "\nsize";
  for (int d = 0; d < grid.dim; ++d) out << ' ' << grid.size(d);
  out << "\norigin";
  for (int d = 0; d < grid.dim; ++d) out << ' ' << grid.origin(d);
  out << "\nspacing";
  for (int d = 0; d < grid.dim; ++d) out << ' ' << grid.spacing(d);
  out << "\nvalues\n";
  const Eigen::Index nx = grid.size(0);
  for (Eigen::Index i = 0; i < grid.num_cells(); ++i) out << grid.values(i) << ((i + 1) % nx == 0 ? '\n' : ' ');
  file.commit();
}

// ---------------------------------------------------------------- npy

namespace {

constexpr char kNpyMagic[] = "\x93NUMPY";

struct NpyHeader {
  std::string descr;
  bool fortran = false;
  std::vector<long long> shape;
};

// Parses the header dict {'descr': '<f8', 'fortran_order': False, 'shape': (25, 25), }.
// `base` is the byte offset of the dict in the file, for messages.
NpyHeader parse_npy_header(const std::string& path, const std::string& h, std::size_t base) {
  auto fail = [&](std::size_t at, const std::string& what) {
    return input_error(path + ": byte " + std::to_string(base + at) + ": " + what);
  };
  auto find_key = [&](const std::string& key) {
    const std::size_t k = h.find("'" + key + "'");
    if (k == std::string::npos) throw fail(0, "header has no '" + key + "' (expected a numpy header dict)");
    std::size_t p = h.find(':', k);
    if (p == std::string::npos) throw fail(k, "no ':' after '" + key + "'");
    ++p;
    while (p < h.size() && h[p] == ' ') ++p;
    return p;
  };
  NpyHeader out;
  std::size_t p = find_key("descr");
  if (p >= h.size() || (h[p] != '\'' && h[p] != '"')) throw fail(p, "descr is not a string");
  const std::size_t q = h.find(h[p], p + 1);
  if (q == std::string::npos) throw fail(p, "unterminated descr string");
  out.descr = h.substr(p + 1, q - p - 1);
  p = find_key("fortran_order");
  if (h.compare(p, 4, "True") == 0) {
    out.fortran = true;
  } else if (h.compare(p, 5, "False") == 0) {
    out.fortran = false;
  } else {
    throw fail(p, "fortran_order is not True or False");
  }
  p = find_key("shape");
  if (p >= h.size() || h[p] != '(') throw fail(p, "shape is not a tuple (expected e.g. (25, 25))");
  const std::size_t close = h.find(')', p);
  if (close == std::string::npos) throw fail(p, "unterminated shape tuple");
  std::string inner = h.substr(p + 1, close - p - 1);
  std::replace(inner.begin(), inner.end(), ',', ' ');
  std::istringstream words(inner);
  std::string t;
  while (words >> t) {
    long long n = 0;
    if (!parse_int(t, n) || n < 0) throw fail(p, "shape entry '" + t + "' is not a non-negative integer");
    out.shape.push_back(n);
  }
  return out;
}

template <typename T>
T read_le(const std::string& bytes, std::size_t at) {
  T v;
  std::memcpy(&v, bytes.data() + at, sizeof(T));
  return v;
}

}  // namespace

Grid read_npy_grid(const std::string& path, const NpyReadOptions& options) {
  const std::string bytes = read_whole_file(path);
  auto fail = [&](std::size_t at, const std::string& what) {
    return input_error(path + ": byte " + std::to_string(at) + ": " + what);
  };
  if (bytes.size() < 10 || bytes.compare(0, 6, kNpyMagic, 6) != 0) {
    throw fail(0, "not a .npy file (expected the magic \\x93NUMPY and a header)");
  }
  const int major = static_cast<unsigned char>(bytes[6]), minor = static_cast<unsigned char>(bytes[7]);
  std::size_t header_len = 0, header_start = 0;
  if (major == 1) {
    header_len = read_le<std::uint16_t>(bytes, 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) throw fail(bytes.size(), "file truncated inside the header length");
    header_len = read_le<std::uint32_t>(bytes, 8);
    header_start = 12;
  } else {
    throw fail(6, "unsupported .npy version " + std::to_string(major) + "." + std::to_string(minor) +
                      " (expected 1.0, 2.0 or 3.0)");
  }
  if (header_start + header_len > bytes.size()) {
    throw fail(8, "header length " + std::to_string(header_len) + " runs past the end of the file (" +
                      std::to_string(bytes.size()) + " bytes; truncated file?)");
  }
  const NpyHeader h = parse_npy_header(path, bytes.substr(header_start, header_len), header_start);
  std::size_t item = 0;
  if (h.descr == "<f8") {
    item = 8;
  } else if (h.descr == "<f4") {
    item = 4;
  } else {
    throw fail(header_start, "dtype '" + h.descr + "' is not supported (expected '<f8' or '<f4')");
  }
  if (h.shape.size() != 2 && h.shape.size() != 3) {
    throw fail(header_start, "array of shape " + shape_text(h.shape) +
                                 " (expected a 2-D (ny, nx) or 3-D (nz, ny, nx) array)");
  }
  const std::string where = path + ": byte " + std::to_string(header_start) + ": shape";
  const long long count = checked_count(h.shape, where);
  const std::size_t data_start = header_start + header_len;
  const std::size_t need = static_cast<std::size_t>(count) * item;
  const std::size_t have = bytes.size() - data_start;
  if (have < need) {
    throw fail(bytes.size(), "file truncated: shape " + shape_text(h.shape) + " of '" + h.descr + "' needs " +
                                 std::to_string(need) + " data bytes, the file has " + std::to_string(have));
  }
  if (have > need) {
    throw fail(data_start + need, std::to_string(have - need) + " bytes after the data (the header's shape " +
                                      shape_text(h.shape) + " does not match the data)");
  }

  Grid g;
  g.dim = static_cast<int>(h.shape.size());
  g.size.resize(g.dim);
  for (int d = 0; d < g.dim; ++d) g.size(d) = static_cast<int>(h.shape[static_cast<std::size_t>(g.dim - 1 - d)]);
  g.origin = options.origin.size() ? options.origin : Eigen::VectorXd::Ones(g.dim);
  g.spacing = options.spacing.size() ? options.spacing : Eigen::VectorXd::Ones(g.dim);
  if (g.origin.size() != g.dim || g.spacing.size() != g.dim) {
    throw usage_error(path + ": origin/spacing options have the wrong length for a " + std::to_string(g.dim) +
                      "-D grid");
  }
  g.values.resize(count);
  for (long long e = 0; e < count; ++e) {
    const std::size_t at = data_start + static_cast<std::size_t>(e) * item;
    const double v = item == 8 ? read_le<double>(bytes, at) : static_cast<double>(read_le<float>(bytes, at));
    // Element e's array index (n0, n1[, n2]): C order has the last axis fastest, Fortran the first.
    long long rem = e, linear = 0;
    std::vector<long long> idx(h.shape.size());
    if (h.fortran) {
      for (std::size_t a = 0; a < h.shape.size(); ++a) { idx[a] = rem % h.shape[a]; rem /= h.shape[a]; }
    } else {
      for (std::size_t a = h.shape.size(); a-- > 0;) { idx[a] = rem % h.shape[a]; rem /= h.shape[a]; }
    }
    // Array axes are (z, y, x) / (y, x); the grid is x fastest.
    for (std::size_t a = 0; a < h.shape.size(); ++a) linear = linear * h.shape[a] + idx[a];
    if (!std::isfinite(v)) {
      throw fail(at, "element " + shape_text(idx) + " is not finite (" + number_text(v) + "; expected a finite number)");
    }
    g.values(linear) = v;
  }
  g.validate(path);
  return g;
}

void write_npy_grid(const std::string& path, const Grid& grid, const NpyWriteOptions& options) {
  grid.validate("write_npy_grid(" + path + ")");
  if (options.version < 1 || options.version > 3) throw usage_error("npy version (expected 1, 2 or 3)");
  std::vector<long long> shape;
  for (int d = grid.dim - 1; d >= 0; --d) shape.push_back(grid.size(d));
  std::string dict = std::string("{'descr': '") + (options.float32 ? "<f4" : "<f8") +
                     "', 'fortran_order': " + (options.fortran_order ? "True" : "False") +
                     ", 'shape': " + shape_text(shape) + ", }";
  const std::size_t prefix = options.version == 1 ? 10 : 12;
  std::size_t total = prefix + dict.size() + 1;
  dict.append((64 - total % 64) % 64, ' ');
  dict += '\n';
  if (options.version == 1 && dict.size() > 65535) throw usage_error("npy header too long for version 1.0");

  std::string out(kNpyMagic, 6);
  out += static_cast<char>(options.version);
  out += '\0';
  if (options.version == 1) {
    const auto len = static_cast<std::uint16_t>(dict.size());
    out.append(reinterpret_cast<const char*>(&len), 2);
  } else {
    const auto len = static_cast<std::uint32_t>(dict.size());
    out.append(reinterpret_cast<const char*>(&len), 4);
  }
  out += dict;
  const Eigen::Index n = grid.num_cells();
  for (Eigen::Index e = 0; e < n; ++e) {
    // Element e in file order -> grid linear index.
    Eigen::Index linear = e;
    if (options.fortran_order) {
      // Fortran order over the array axes (z, y, x) = reverse of the grid's x-fastest order.
      Eigen::Index rem = e;
      Eigen::VectorXi arr(grid.dim);  // arr(a) = index along array axis a
      for (int a = 0; a < grid.dim; ++a) {
        const int axis_size = grid.size(grid.dim - 1 - a);
        arr(a) = static_cast<int>(rem % axis_size);
        rem /= axis_size;
      }
      linear = 0;
      for (int a = 0; a < grid.dim; ++a) linear = linear * grid.size(grid.dim - 1 - a) + arr(a);
    }
    const double v = grid.values(linear);
    if (options.float32) {
      const float f = static_cast<float>(v);
      out.append(reinterpret_cast<const char*>(&f), 4);
    } else {
      out.append(reinterpret_cast<const char*>(&v), 8);
    }
  }
  gp::write_file_atomically(path, out);
}

// ---------------------------------------------------------------- grid -> training

bool survives_thinning(const Eigen::VectorXi& index, int stride) {
  if (stride <= 1) return true;
  for (Eigen::Index d = 0; d < index.size(); ++d) {
    if (index(d) % stride != 0) return false;
  }
  return true;
}

gp::TrainingData grid_to_training(const Grid& grid, const GridTrainingOptions& options, GridSelection* selection) {
  grid.validate();
  if (!(options.truncation > 0.0)) throw usage_error("truncation must be > 0 (or infinity for none)");
  if (options.thin_truncated_stride < 1) throw usage_error("thin_truncated_stride must be >= 1");
  if (!(options.noise_std > 0.0) || !std::isfinite(options.noise_std)) {
    throw usage_error("noise_std must be a finite number > 0");
  }
  GridSelection sel;
  sel.cells = grid.num_cells();
  std::vector<Eigen::Index> kept;
  std::vector<double> value;
  for (Eigen::Index i = 0; i < grid.num_cells(); ++i) {
    double v = grid.values(i);
    const bool truncated = std::abs(v) >= options.truncation;
    if (truncated) {
      ++sel.truncated;
      if (!options.keep_truncated || !survives_thinning(grid.cell_index(i), options.thin_truncated_stride)) continue;
      v = std::copysign(options.truncation, v);
      ++sel.kept_truncated;
    }
    kept.push_back(i);
    value.push_back(v);
  }
  sel.kept = static_cast<Eigen::Index>(kept.size());
  if (kept.empty()) throw input_error("grid: no cell is left after dropping the truncated ones (keep some)");
  gp::TrainingData data;
  data.dim = grid.dim;
  data.X.resize(grid.dim, sel.kept);
  data.y.resize(sel.kept);
  for (Eigen::Index j = 0; j < sel.kept; ++j) {
    data.X.col(j) = grid.point(kept[static_cast<std::size_t>(j)]);
    data.y(j) = value[static_cast<std::size_t>(j)];
  }
  data.noise_var = Eigen::VectorXd::Constant(sel.kept, options.noise_std * options.noise_std);
  if (selection) *selection = sel;
  return data;
}

}  // namespace gpis::inputs
