// CSV readers for training observations and query points (schema: docs/cli.md).
#include "gpis/gp/csv_reader.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "gpis/error.h"

namespace gpis::gp {
namespace {

std::string trim(const std::string& s) {
  std::size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(trim(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return fields;
}

// The header plus the data rows of a CSV file, each row with its 1-based line number.
struct Table {
  std::string path;
  long header_line = 0;
  std::vector<std::string> columns;  // lower-cased names
  std::vector<std::pair<long, std::vector<std::string>>> rows;
};

bool skipped(const std::string& trimmed) { return trimmed.empty() || trimmed[0] == '#'; }

// A control byte other than tab, or bytes that are not UTF-8: not a line of a text file.
bool holds_binary(const std::string& line) {
  for (std::size_t i = 0; i < line.size(); ++i) {
    const auto b = static_cast<unsigned char>(line[i]);
    if (b == 0x7F || (b < 0x20 && b != '\t')) return true;
    if (b < 0x80) continue;
    const int follow = (b & 0xE0) == 0xC0 ? 1 : (b & 0xF0) == 0xE0 ? 2 : (b & 0xF8) == 0xF0 ? 3 : -1;
    if (follow < 0 || i + static_cast<std::size_t>(follow) >= line.size()) return true;
    for (int k = 1; k <= follow; ++k)
      if ((static_cast<unsigned char>(line[i + static_cast<std::size_t>(k)]) & 0xC0) != 0x80) return true;
    i += static_cast<std::size_t>(follow);
  }
  return false;
}

Table read_table(const std::string& path, const std::string& expected_header) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw input_error(located(path, 0, std::string("cannot open the file: ") + std::strerror(errno) +
                                           " (expected a readable CSV file)"));
  }
  Table table;
  table.path = path;
  std::string line;
  long line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (line_number == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // UTF-8 BOM
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string trimmed = trim(line);
    if (skipped(trimmed)) continue;
    if (table.header_line == 0) {
      if (holds_binary(trimmed)) {
        throw input_error(located(path, line_number,
                                  "the header line holds binary data, not text (expected a text CSV file whose first "
                                  "line is a header " + expected_header + ")"));
      }
      table.header_line = line_number;
      for (auto& name : split_fields(trimmed)) table.columns.push_back(lower(name));
      std::map<std::string, int> seen;
      for (std::size_t c = 0; c < table.columns.size(); ++c) {
        const std::string& name = table.columns[c];
        if (name.empty()) {
          throw input_error(located(path, line_number,
                                    "empty column name in the header, column " + std::to_string(c + 1) +
                                        " (expected a header " + expected_header + ")"));
        }
        if (seen.count(name)) {
          throw input_error(located(path, line_number, "column '" + name + "' appears twice in the header (expected each column once)"));
        }
        seen[name] = 1;
      }
      continue;
    }
    table.rows.emplace_back(line_number, split_fields(trimmed));
  }
  if (in.bad()) {
    throw input_error(located(path, 0, "read error (expected a readable CSV file)"));
  }
  if (table.header_line == 0) {
    throw input_error(located(path, 0, "empty file (expected a header line " + expected_header + ")"));
  }
  if (table.rows.empty()) {
    throw input_error(located(path, table.header_line,
                              "no data rows after the header (expected at least one row)"));
  }
  for (const auto& [number, fields] : table.rows) {
    if (fields.size() != table.columns.size()) {
      throw input_error(located(path, number,
                                std::to_string(fields.size()) + " fields (expected " +
                                    std::to_string(table.columns.size()) + ", one per header column)"));
    }
  }
  return table;
}

// A finite number, or an Input error naming the file, line and column.
double parse_number(const Table& table, long line, const std::string& column, const std::string& text) {
  const char* begin = text.data();
  const char* end = text.data() + text.size();
  if (begin != end && *begin == '+') ++begin;  // from_chars takes no leading '+'
  double value = 0.0;
  const auto result = std::from_chars(begin, end, value);
  if (text.empty() || result.ec == std::errc::invalid_argument || result.ptr != end) {
    throw input_error(located(table.path, line,
                              "column '" + column + "': '" + text + "' is not a number (expected a finite decimal number)"));
  }
  if (result.ec == std::errc::result_out_of_range) {
    throw input_error(located(table.path, line,
                              "column '" + column + "': '" + text + "' is out of the range of a double (expected a finite decimal number)"));
  }
  if (!std::isfinite(value)) {
    throw input_error(located(table.path, line,
                              "column '" + column + "': '" + text + "' is not finite (expected a finite decimal number)"));
  }
  return value;
}

std::string format_number(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

int column_index(const Table& table, const std::string& name) {
  const auto it = std::find(table.columns.begin(), table.columns.end(), name);
  return it == table.columns.end() ? -1 : static_cast<int>(it - table.columns.begin());
}

const char* kTrainingHeader = "naming the columns x,y[,z], one of f|sdf|tsdf|value, and optionally noise and nx,ny[,nz]";

}  // namespace

TrainingData read_training_csv(const std::string& path, const CsvOptions& options) {
  const Table table = read_table(path, kTrainingHeader);
  const long h = table.header_line;

  // ---- which column is what
  const std::vector<std::string> known = {"x", "y", "z", "f", "sdf", "tsdf", "value", "noise", "nx", "ny", "nz"};
  for (const auto& name : table.columns) {
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      throw input_error(located(path, h, "unknown column '" + name + "' in the header (expected only x, y, z, "
                                         "f|sdf|tsdf|value, noise, nx, ny, nz)"));
    }
  }
  const int cx = column_index(table, "x"), cy = column_index(table, "y"), cz = column_index(table, "z");
  if (cx < 0 || cy < 0) {
    throw input_error(located(path, h, std::string("missing column '") + (cx < 0 ? "x" : "y") +
                                           "' in the header (expected a header " + kTrainingHeader + ")"));
  }
  const int dim = cz >= 0 ? 3 : 2;
  int cvalue = -1;
  std::string value_name;
  for (const char* name : {"f", "sdf", "tsdf", "value"}) {
    const int c = column_index(table, name);
    if (c < 0) continue;
    if (cvalue >= 0) {
      throw input_error(located(path, h, "two value columns, '" + value_name + "' and '" + name +
                                             "' (expected exactly one of f|sdf|tsdf|value)"));
    }
    cvalue = c;
    value_name = name;
  }
  if (cvalue < 0) {
    throw input_error(located(path, h, "missing value column (expected one of f|sdf|tsdf|value)"));
  }
  const int cnoise = column_index(table, "noise");
  if (cnoise < 0 && !options.fixed_noise_std) {
    throw input_error(located(path, h, "missing column 'noise' (expected a noise column, or a fixed noise "
                                       "standard deviation, e.g. --noise fixed:0.05)"));
  }
  const int cn[3] = {column_index(table, "nx"), column_index(table, "ny"), column_index(table, "nz")};
  const bool any_normal = cn[0] >= 0 || cn[1] >= 0 || cn[2] >= 0;
  if (any_normal) {
    for (int i = 0; i < dim; ++i) {
      if (cn[i] < 0) {
        throw input_error(located(path, h, std::string("missing column '") + "n" + "xyz"[i] +
                                               "' (expected all of nx,ny" + (dim == 3 ? ",nz" : "") +
                                               " or no normals)"));
      }
    }
    if (dim == 2 && cn[2] >= 0) {
      throw input_error(located(path, h, "column 'nz' in a 2-D file (expected nz only with a z column)"));
    }
  }
  if (options.fixed_noise_std && !(*options.fixed_noise_std > 0.0 && std::isfinite(*options.fixed_noise_std))) {
    throw input_error(located(path, 0, "fixed noise standard deviation " + format_number(*options.fixed_noise_std) +
                                           " is not positive (expected a finite value > 0)"));
  }
  const bool use_gradients = any_normal && options.normals == CsvOptions::Normals::Gradients;
  if (use_gradients && !(options.gradient_noise_std > 0.0 && std::isfinite(options.gradient_noise_std))) {
    throw input_error(located(path, 0, "gradient noise standard deviation " + format_number(options.gradient_noise_std) +
                                           " is not positive (expected a finite value > 0)"));
  }

  // ---- the rows
  const Eigen::Index n = static_cast<Eigen::Index>(table.rows.size());
  TrainingData data;
  data.dim = dim;
  data.X.resize(dim, n);
  data.y.resize(n);
  data.noise_var.resize(n);
  std::vector<Eigen::VectorXd> grad_points, grads;
  const int coord[3] = {cx, cy, cz};
  for (Eigen::Index j = 0; j < n; ++j) {
    // Plain references, not a structured binding: C++17 lambdas cannot capture those (clang rejects it).
    const long line = table.rows[static_cast<std::size_t>(j)].first;
    const std::vector<std::string>& fields = table.rows[static_cast<std::size_t>(j)].second;
    auto number = [&](int c) { return parse_number(table, line, table.columns[static_cast<std::size_t>(c)], fields[static_cast<std::size_t>(c)]); };
    for (int i = 0; i < dim; ++i) data.X(i, j) = number(coord[i]);
    data.y(j) = number(cvalue);
    if (options.fixed_noise_std) {
      if (cnoise >= 0) number(cnoise);  // still a well-formed file
      data.noise_var(j) = *options.fixed_noise_std * *options.fixed_noise_std;
    } else {
      const double noise = number(cnoise);
      if (!(noise > 0.0)) {
        throw input_error(located(path, line, "column 'noise': " + fields[static_cast<std::size_t>(cnoise)] +
                                                  " is not positive (expected a noise > 0)"));
      }
      data.noise_var(j) = options.noise_meaning == CsvOptions::NoiseMeaning::Variance ? noise : noise * noise;
      if (!(data.noise_var(j) > 0.0) || !std::isfinite(data.noise_var(j))) {
        throw input_error(located(path, line, "column 'noise': " + fields[static_cast<std::size_t>(cnoise)] +
                                                  " gives a variance that is not a positive finite number"
                                                  " (expected a noise whose square is representable)"));
      }
    }
    if (any_normal) {
      Eigen::VectorXd normal(dim);
      for (int i = 0; i < dim; ++i) normal(i) = number(cn[i]);
      if (use_gradients && normal.squaredNorm() > 0.0) {  // a zero normal is "no normal here"
        grad_points.push_back(data.X.col(j));
        grads.push_back(normal);
      }
    }
  }
  const Eigen::Index m = static_cast<Eigen::Index>(grads.size());
  data.grad_X.resize(dim, m);
  data.grad.resize(dim, m);
  data.grad_noise_var = Eigen::VectorXd::Constant(m, options.gradient_noise_std * options.gradient_noise_std);
  for (Eigen::Index k = 0; k < m; ++k) {
    data.grad_X.col(k) = grad_points[static_cast<std::size_t>(k)];
    data.grad.col(k) = grads[static_cast<std::size_t>(k)];
  }
  data.validate(path);
  return data;
}

Points read_points_csv(const std::string& path, int dim) {
  if (dim != 2 && dim != 3) {
    throw usage_error("read_points_csv: dimension " + std::to_string(dim) + " (expected 2 or 3)");
  }
  const std::string expected = dim == 2 ? "naming the columns x,y" : "naming the columns x,y,z";
  const Table table = read_table(path, expected);
  const int coord[3] = {column_index(table, "x"), column_index(table, "y"), column_index(table, "z")};
  for (int i = 0; i < dim; ++i) {
    if (coord[i] < 0) {
      throw input_error(located(path, table.header_line, std::string("missing column '") + "xyz"[i] +
                                                             "' in the header (expected a header " + expected + ")"));
    }
  }
  if (dim == 2 && coord[2] >= 0) {
    throw input_error(located(path, table.header_line,
                              "column 'z' in the query file of a 2-D model (expected columns x,y)"));
  }
  Points Q(dim, static_cast<Eigen::Index>(table.rows.size()));
  for (std::size_t j = 0; j < table.rows.size(); ++j) {
    const auto& [line, fields] = table.rows[j];
    for (int i = 0; i < dim; ++i) {
      const auto c = static_cast<std::size_t>(coord[i]);
      Q(i, static_cast<Eigen::Index>(j)) = parse_number(table, line, table.columns[c], fields[c]);
    }
  }
  return Q;
}

}  // namespace gpis::gp
