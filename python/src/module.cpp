// The `gpis._native` extension module: error translation, the conversions of common.h, and
// the inputs (bundled objects, renderings, readers). The GP and the grasp stages are in
// bind_gp.cpp and bind_grasp.cpp.
#include <cmath>
#include <sstream>

#include "common.h"
#include "gpis/cancelled.h"
#include "gpis/gp/allocator.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/inputs/depth_sensor.h"
#include "gpis/inputs/mesh.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/point_cloud.h"
#include "gpis/inputs/tsdf.h"

namespace gpis::python {

void bind_gp(py::module_& m);
void bind_grasp(py::module_& m);

namespace {

std::string shape_text(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

template <class Owner>
py::capsule owner_capsule(Owner* p) {
  return py::capsule(p, [](void* q) { delete static_cast<Owner*>(q); });
}

}  // namespace

// ---------------------------------------------------------------- inputs
Array as_array(const py::handle& obj, const std::string& name) {
  if (obj.is_none()) throw usage_error(name + ": expected a numeric array, got None");
  Array a = Array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw usage_error(name + ": expected a numeric array, got " + std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
  return a;
}

Eigen::MatrixXd points_in(const py::handle& obj, const std::string& name, int dim) {
  const Array a = as_array(obj, name);
  const std::string expected = dim > 0 ? "(n, " + std::to_string(dim) + ")" : "(n, d) with d = 1, 2 or 3";
  if (a.ndim() != 2 || (dim > 0 && a.shape(1) != dim) || (dim == 0 && (a.shape(1) < 1 || a.shape(1) > 3)))
    throw usage_error(name + ": expected an array of shape " + expected + ", got shape " + shape_text(a));
  const Eigen::Index n = a.shape(0), d = a.shape(1);
  // (n, d) in C order is d x n in column order: read in place.
  const Eigen::Map<const Eigen::MatrixXd> map(a.data(), d, n);
  for (Eigen::Index j = 0; j < n; ++j)
    if (!map.col(j).allFinite())
      throw input_error(name + ": row " + std::to_string(j) + " is not finite (expected finite coordinates)");
  return map;
}

Eigen::VectorXd vector_in(const py::handle& obj, const std::string& name, Eigen::Index size, bool finite) {
  const Array a = as_array(obj, name);
  if (a.ndim() != 1 || (size >= 0 && a.shape(0) != size))
    throw usage_error(name + ": expected an array of shape (" + (size >= 0 ? std::to_string(size) : "n") + ",), got shape " +
                      shape_text(a));
  const Eigen::Map<const Eigen::VectorXd> map(a.data(), a.shape(0));
  if (finite)
    for (Eigen::Index i = 0; i < map.size(); ++i)
      if (!std::isfinite(map[i]))
        throw input_error(name + ": entry " + std::to_string(i) + " is not finite (expected finite values)");
  return map;
}

Eigen::VectorXd scalar_or_vector_in(const py::handle& obj, const std::string& name, Eigen::Index n) {
  if (py::isinstance<py::float_>(obj) || py::isinstance<py::int_>(obj)) {
    const double v = obj.cast<double>();
    if (!std::isfinite(v)) throw input_error(name + ": " + std::to_string(v) + " is not finite");
    return Eigen::VectorXd::Constant(n, v);
  }
  return vector_in(obj, name, n);
}

// ---------------------------------------------------------------- outputs
py::array vector_out(Eigen::VectorXd v) {
  auto* p = new Eigen::VectorXd(std::move(v));
  return py::array_t<double>({p->size()}, {static_cast<py::ssize_t>(sizeof(double))}, p->data(), owner_capsule(p));
}

py::array points_out(Eigen::MatrixXd m) {
  auto* p = new Eigen::MatrixXd(std::move(m));
  const auto s = static_cast<py::ssize_t>(sizeof(double));
  return py::array_t<double>({p->cols(), p->rows()}, {s * p->rows(), s}, p->data(), owner_capsule(p));
}

py::array matrix_out(Eigen::MatrixXd m) {
  auto* p = new Eigen::MatrixXd(std::move(m));
  const auto s = static_cast<py::ssize_t>(sizeof(double));
  return py::array_t<double>({p->rows(), p->cols()}, {s, s * p->rows()}, p->data(), owner_capsule(p));
}

py::dict summary_dict(const solvers::Summary& s) {
  py::dict d;
  d["termination"] = solvers::to_string(s.termination);
  d["message"] = s.message;
  d["iterations"] = s.iterations;
  d["residual"] = s.residual;
  d["jitter"] = s.jitter;
  d["jitter_attempts"] = s.jitter_attempts;
  d["seconds"] = s.seconds;
  d["peak_memory_bytes"] = s.peak_memory_bytes;
  return d;
}

py::object json_to_python(const nlohmann::json& j) {
  using T = nlohmann::json::value_t;
  switch (j.type()) {
    case T::null: return py::none();
    case T::boolean: return py::bool_(j.get<bool>());
    case T::number_integer: return py::int_(j.get<std::int64_t>());
    case T::number_unsigned: return py::int_(j.get<std::uint64_t>());
    case T::number_float: return py::float_(j.get<double>());
    case T::string: return py::str(j.get_ref<const std::string&>());
    case T::object: {
      py::dict d;
      for (auto it = j.begin(); it != j.end(); ++it) d[py::str(it.key())] = json_to_python(it.value());
      return std::move(d);
    }
    case T::array: {
      // A non-empty array of numbers becomes a numpy array (int64 if every entry is an integer).
      bool numbers = !j.empty(), integers = true;
      for (const auto& v : j) {
        if (!v.is_number()) numbers = false;
        if (!v.is_number_integer()) integers = false;
      }
      if (numbers) {
        if (integers) {
          py::array_t<std::int64_t> a(static_cast<py::ssize_t>(j.size()));
          auto* out = a.mutable_data();
          for (std::size_t i = 0; i < j.size(); ++i) out[i] = j[i].get<std::int64_t>();
          return std::move(a);
        }
        py::array_t<double> a(static_cast<py::ssize_t>(j.size()));
        auto* out = a.mutable_data();
        for (std::size_t i = 0; i < j.size(); ++i) out[i] = j[i].get<double>();
        return std::move(a);
      }
      py::list l;
      for (const auto& v : j) l.append(json_to_python(v));
      return std::move(l);
    }
    default: return py::none();  // binary and discarded values do not occur in gpis reports
  }
}

nlohmann::json python_to_json(const py::handle& obj, const std::string& name) {
  if (obj.is_none()) return nullptr;
  if (PyBool_Check(obj.ptr())) return obj.cast<bool>();
  if (PyLong_Check(obj.ptr())) return obj.cast<std::int64_t>();
  if (PyFloat_Check(obj.ptr())) return obj.cast<double>();
  if (PyUnicode_Check(obj.ptr())) return obj.cast<std::string>();
  if (py::isinstance<py::dict>(obj)) {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& kv : py::reinterpret_borrow<py::dict>(obj))
      j[py::str(kv.first).cast<std::string>()] = python_to_json(kv.second, name);
    return j;
  }
  if (py::isinstance<py::list>(obj) || py::isinstance<py::tuple>(obj)) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& v : obj) j.push_back(python_to_json(v, name));
    return j;
  }
  if (py::hasattr(obj, "tolist")) return python_to_json(obj.attr("tolist")(), name);  // numpy arrays and scalars
  throw usage_error(name + ": cannot read a " + std::string(py::str(py::type::of(obj).attr("__name__"))) +
                    " (expected numbers, strings, lists and dicts)");
}

// ---------------------------------------------------------------- the inputs
namespace {

py::dict training_dict(const gp::TrainingData& d) {
  py::dict out;
  out["X"] = points_out(d.X);
  out["y"] = vector_out(d.y);
  out["noise"] = vector_out(d.noise_var);
  if (d.num_gradients() > 0) {
    out["gradient_points"] = points_out(d.grad_X);
    out["gradients"] = points_out(d.grad);
    out["gradient_noise"] = vector_out(d.grad_noise_var);
  }
  return out;
}

py::dict cloud_dict(const inputs::PointCloud& c) {
  py::dict out;
  out["points"] = points_out(c.points);
  out["normals"] = c.has_normals() ? py::object(points_out(c.normals)) : py::object(py::none());
  return out;
}

inputs::PointCloud cloud_in(const py::handle& points, const py::handle& normals) {
  inputs::PointCloud c;
  c.points = points_in(points, "points");
  c.dim = static_cast<int>(c.points.rows());
  c.normals.resize(c.dim, 0);
  if (!normals.is_none()) c.normals = points_in(normals, "normals", c.dim);
  if (c.normals.cols() > 0 && c.normals.cols() != c.points.cols())
    throw usage_error("normals: " + std::to_string(c.normals.cols()) + " rows for " + std::to_string(c.points.cols()) +
                      " points (expected one per point)");
  c.validate("points");
  return c;
}

void bind_inputs(py::module_& m) {
  m.def("objects", [] {
    py::list out;
    for (const auto& o : inputs::bundled_objects()) {
      py::dict d;
      d["name"] = o.name;
      d["dim"] = o.dim;
      d["description"] = o.description;
      d["workspace_lower"] = vector_out(o.workspace_lower);
      d["workspace_upper"] = vector_out(o.workspace_upper);
      d["center"] = vector_out(o.center);
      d["sdf_exact"] = o.sdf_exact;
      out.append(d);
    }
    return out;
  }, "The bundled objects (as `gpis objects --json`): a list of dicts with name, dim, description,\n"
     "workspace_lower, workspace_upper, center and sdf_exact.");

  m.def("signed_distance", [](const std::string& name, const py::object& points) {
    const auto& info = inputs::find_object(name);
    const Eigen::MatrixXd P = points_in(points, "points", info.dim);
    return vector_out(without_gil(nullptr, [&] { return inputs::signed_distance(name, P); }));
  }, "The exact signed distance of a bundled object (f < 0 inside) at points of shape (n, d).",
     py::arg("object"), py::arg("points"));

  const inputs::TsdfOptions t{};
  m.def("render_tsdf", [](const std::string& object, int resolution, double truncation, double noise_std,
                          std::uint64_t seed, bool keep_truncated, int thin, bool occlude, const py::object& view) {
    inputs::TsdfOptions o;
    o.resolution = resolution;
    o.truncation = truncation;
    o.noise_std = noise_std;
    o.seed = seed;
    o.keep_truncated = keep_truncated;
    o.thin_truncated_stride = thin;
    o.occlude = occlude;
    if (!view.is_none()) {
      o.view_position = vector_in(view, "view_position", inputs::find_object(object).dim);
      o.occlude = true;
    }
    const auto r = without_gil(nullptr, [&] { return inputs::render_tsdf_full(object, o); });
    py::dict out = training_dict(r.data);
    out["normals"] = points_out(r.normals);
    out["spacing"] = r.spacing;
    out["nodes"] = r.selection.cells;
    out["kept"] = r.selection.kept;
    return out;
  }, "Render a bundled object to a noisy truncated signed-distance grid (the paper's Fig. 2), as\n"
     "`gpis render --source tsdf` does. Returns a dict: X (n, d), y (n,), noise (n,) variances,\n"
     "normals (n, d) (the exact SDF gradient, zero at truncated nodes), spacing (world units per\n"
     "grid cell), nodes and kept. truncation and noise_std are in grid cells. view_position (or\n"
     "occlude=True for the default view) keeps only the nodes a camera there sees.",
     py::arg("object"), py::kw_only(), py::arg("resolution") = t.resolution, py::arg("truncation") = t.truncation,
     py::arg("noise_std") = t.noise_std, py::arg("seed") = t.seed, py::arg("keep_truncated") = t.keep_truncated,
     py::arg("thin") = t.thin_truncated_stride, py::arg("occlude") = t.occlude, py::arg("view_position") = py::none());

  const inputs::DepthSensorOptions ds{};
  m.def("render_depth", [](const std::string& object, const py::object& position, const py::object& look_at,
                           double fov_deg, int num_rays, int image_width, int image_height, int free_space_samples,
                           bool normals_as_gradients, std::uint64_t seed, int views, int interior_samples) {
    const int dim = inputs::find_object(object).dim;
    inputs::DepthSensorOptions o;
    if (!position.is_none()) o.position = vector_in(position, "position", dim);
    if (!look_at.is_none()) o.look_at = vector_in(look_at, "look_at", dim);
    o.fov_deg = fov_deg;
    o.num_rays = num_rays;
    o.image_width = image_width;
    o.image_height = image_height;
    o.free_space_samples = free_space_samples;
    o.normals_as_gradients = normals_as_gradients;
    o.seed = seed;
    o.views = views;
    o.interior_samples = interior_samples;
    o.point_to_plane = views > 1 || interior_samples > 0;
    const auto v = without_gil(nullptr, [&] { return inputs::simulate_depth_view(object, o); });
    py::dict out = training_dict(v.data);
    out["surface_points"] = v.num_surface;
    out["free_points"] = v.num_free;
    out["interior_points"] = v.num_interior;
    out["true_hits"] = points_out(v.true_hits);
    out["surface_normals"] = points_out(v.normals);
    out["camera_position"] = vector_out(v.camera_position);
    out["camera_direction"] = vector_out(v.camera_direction);
    return out;
  }, "A simulated depth scan of a bundled object (the paper's Fig. 1), as `gpis render --source\n"
     "depth`: surface points (f = 0), then free-space points, then interior points (interior_samples\n"
     "per hit in the band behind it). views > 1 fuses that many cameras turned about the vertical.\n"
     "Returns a dict with X, y, noise (variances), surface_points, free_points, interior_points,\n"
     "true_hits, surface_normals (the observed unit normals at the surface points) and the first\n"
     "camera's pose.",
     py::arg("object"), py::kw_only(), py::arg("position") = py::none(), py::arg("look_at") = py::none(),
     py::arg("fov_deg") = ds.fov_deg, py::arg("num_rays") = ds.num_rays, py::arg("image_width") = ds.image_width,
     py::arg("image_height") = ds.image_height, py::arg("free_space_samples") = ds.free_space_samples,
     py::arg("normals_as_gradients") = ds.normals_as_gradients, py::arg("seed") = ds.seed,
     py::arg("views") = ds.views, py::arg("interior_samples") = ds.interior_samples);

  m.def("read_point_cloud", [](const std::string& path) {
    return cloud_dict(without_gil(nullptr, [&] { return inputs::read_point_cloud(path); }));
  }, "Read a point cloud (.ply, .pcd, .xyz/.csv/.txt/.pts): a dict with points (n, d) and normals\n"
     "(n, d) or None.", py::arg("path"));

  m.def("write_point_cloud", [](const std::string& path, const py::object& points, const py::object& normals) {
    const inputs::PointCloud c = cloud_in(points, normals);
    without_gil(nullptr, [&] { inputs::write_point_cloud(path, c); return 0; });
  }, "Write a point cloud, format by extension (PLY and PCD 3-D only; XYZ 2-D or 3-D), atomically.",
     py::arg("path"), py::arg("points"), py::arg("normals") = py::none());

  const inputs::CloudTrainingOptions ct{};
  m.def("cloud_to_training", [](const py::object& points, const py::object& normals, const std::string& normal_use,
                                double offset, double surface_noise_std, double voxel_size, int neighbours) {
    const inputs::PointCloud c = cloud_in(points, normals);
    inputs::CloudTrainingOptions o;
    if (normal_use == "offset") o.normal_use = inputs::CloudTrainingOptions::NormalUse::OffSurface;
    else if (normal_use == "gradients") o.normal_use = inputs::CloudTrainingOptions::NormalUse::Gradients;
    else if (normal_use == "none") o.normal_use = inputs::CloudTrainingOptions::NormalUse::SurfaceOnly;
    else throw usage_error("normal_use: '" + normal_use + "' (expected offset, gradients or none)");
    o.offset = offset;
    o.surface_noise_std = surface_noise_std;
    o.voxel_size = voxel_size;
    o.estimation.neighbours = neighbours;
    inputs::CloudTrainingReport report;
    const auto d = without_gil(nullptr, [&] { return inputs::cloud_to_training(c, o, &report); });
    py::dict out = training_dict(d);
    out["summary"] = report.summary();
    return out;
  }, "A point cloud to a GPIS training set, as `gpis cloud`: normal_use 'offset' (f = +-eps at\n"
     "p +- eps n, Carr et al.), 'gradients' (normals as gradient observations) or 'none' (f = 0\n"
     "only). Missing normals are estimated (PCA over `neighbours` points, spanning-tree orientation).\n"
     "Negative offset / surface_noise_std: 1% / 0.1% of the bounding-box diagonal; voxel_size > 0\n"
     "downsamples first. Returns a training dict (X, y, noise and, for gradients, gradient_points,\n"
     "gradients, gradient_noise) with a one-line summary.",
     py::arg("points"), py::arg("normals") = py::none(), py::kw_only(), py::arg("normal_use") = "offset",
     py::arg("offset") = ct.offset, py::arg("surface_noise_std") = ct.surface_noise_std,
     py::arg("voxel_size") = ct.voxel_size, py::arg("neighbours") = ct.estimation.neighbours);

  m.def("read_mesh", [](const std::string& path) {
    const auto mesh = without_gil(nullptr, [&] { return inputs::read_mesh(path); });
    py::dict out;
    out["vertices"] = points_out(mesh.vertices);
    py::array_t<std::int64_t> faces({mesh.faces.cols(), static_cast<Eigen::Index>(3)});
    auto f = faces.mutable_unchecked<2>();
    for (Eigen::Index j = 0; j < mesh.faces.cols(); ++j)
      for (int i = 0; i < 3; ++i) f(j, i) = mesh.faces(i, j);
    out["faces"] = faces;
    return out;
  }, "Read a triangle mesh (.obj, .stl, .ply): a dict with vertices (nv, 3) and faces (nf, 3),\n"
     "vertex indices from 0.", py::arg("path"));

  const gp::CsvOptions csv{};
  m.def("read_training_csv", [](const std::string& path, const std::string& noise, const py::object& fixed_noise_std,
                                bool normals, double normal_noise_std) {
    gp::CsvOptions o;
    if (noise == "variance") o.noise_meaning = gp::CsvOptions::NoiseMeaning::Variance;
    else if (noise == "std") o.noise_meaning = gp::CsvOptions::NoiseMeaning::StandardDeviation;
    else throw usage_error("noise: '" + noise + "' (expected variance or std: what the noise column holds)");
    if (!fixed_noise_std.is_none()) o.fixed_noise_std = fixed_noise_std.cast<double>();
    o.normals = normals ? gp::CsvOptions::Normals::Gradients : gp::CsvOptions::Normals::Ignore;
    o.gradient_noise_std = normal_noise_std;
    return training_dict(without_gil(nullptr, [&] { return gp::read_training_csv(path, o); }));
  }, "Read a training CSV (the `gpis fit --data` schema): a dict with X (n, d), y (n,) and noise (n,),\n"
     "the noise as variances whatever the column holds (noise='std' reads it as standard\n"
     "deviations; fixed_noise_std ignores the column). normals=True reads nx,ny[,nz] as gradient\n"
     "observations (gradient_points, gradients, gradient_noise; zero normals skipped).",
     py::arg("path"), py::kw_only(), py::arg("noise") = "variance", py::arg("fixed_noise_std") = py::none(),
     py::arg("normals") = csv.normals == gp::CsvOptions::Normals::Gradients,
     py::arg("normal_noise_std") = csv.gradient_noise_std);

  m.def("keep_freed_memory_for_reuse", &gp::keep_freed_memory_for_reuse,
        "glibc malloc setting the `gpis` tool makes first thing (gpis/gp/allocator.h): large matrices\n"
        "reuse heap memory instead of fresh pages. Process-wide; not made on import.");
}

PyObject* error_class(const char* name) {
  // Kept for the life of the process (the translator may run during interpreter shutdown).
  py::object cls = py::module_::import("gpis.errors").attr(name);
  return cls.release().ptr();
}

}  // namespace

}  // namespace gpis::python

PYBIND11_MODULE(_native, m) {
  using namespace gpis::python;
  m.doc() = "Native part of the gpis package (pybind11); import gpis, not this.";
  static PyObject* const usage = error_class("UsageError");
  static PyObject* const input = error_class("InputError");
  static PyObject* const numerical = error_class("NumericalError");
  static PyObject* const io = error_class("IoError");
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const gpis::Error& e) {
      PyObject* cls = usage;
      switch (e.category()) {
        case gpis::ErrorCategory::Usage: cls = usage; break;
        case gpis::ErrorCategory::Input: cls = input; break;
        case gpis::ErrorCategory::Numerical: cls = numerical; break;
        case gpis::ErrorCategory::Io: cls = io; break;
      }
      PyErr_SetString(cls, e.what());
    } catch (const gpis::Cancelled& e) {
      PyErr_SetString(PyExc_KeyboardInterrupt, e.what());
    }
  });
  bind_inputs(m);
  bind_gp(m);
  bind_grasp(m);
}
