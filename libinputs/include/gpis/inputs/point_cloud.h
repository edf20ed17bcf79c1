#pragma once
// Oriented point clouds (a depth camera's output, the input of the paper's
// Fig. 1) and their conversion to GPIS training sets.
//
// ---- Formats (the parsers are written here: pure functions over a byte buffer,
// so they can be fuzzed; see docs in third_party_notes.md for the decision) ----
//  PLY  ascii, binary_little_endian, binary_big_endian 1.0. The element "vertex"
//       must have x, y, z and may have nx, ny, nz (all three or none), each of
//       any PLY scalar type; other properties and other elements (faces, list
//       properties) are skipped.
//  PCD  v0.7 (and v0.6 headers without VERSION), DATA ascii or binary (little
//       endian); FIELDS x y z [normal_x normal_y normal_z], other fields (rgb,
//       curvature, COUNT > 1 descriptors) skipped. binary_compressed (LZF) is
//       rejected with a message saying so.
//  XYZ/CSV  one point per line, numbers separated by whitespace and/or commas;
//       '#' comments and blank lines skipped. An optional header line names the
//       columns (x, y[, z], and nx, ny[, nz] or normal_x ...; other names skipped;
//       a 2-D cloud needs the header). Without a header: 3 columns (x y z) or 6
//       (x y z nx ny nz).
//
// Every problem is a gpis::Error (Input) naming the source and the line (text)
// or byte offset (binary): "file:line: ..." or "file: byte N: ...": a truncated
// binary body, a header that declares more or fewer points than the body holds,
// non-finite coordinates, normals of zero length (or non-finite). Non-unit
// normals are normalised.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>

#include "gpis/gp/training_data.h"

namespace gpis::inputs {

struct PointCloud {
  int dim = 3;
  Eigen::MatrixXd points;   // dim x n
  Eigen::MatrixXd normals;  // dim x n unit normals, or dim x 0 when the cloud has none
  Eigen::Index size() const { return points.cols(); }
  bool has_normals() const { return normals.cols() > 0; }
  // Throws gpis::Error (Input) naming `source`: sizes, non-finite values, zero normals.
  void validate(const std::string& source = "point cloud") const;
};

enum class CloudFormat { Ply, Pcd, Xyz };
// From the file name's extension: .ply, .pcd, .xyz/.csv/.txt/.pts; throws Usage otherwise.
CloudFormat cloud_format_from_path(const std::string& path);

// Parsers over the whole file's bytes; `source` names it in messages.
PointCloud parse_ply_cloud(std::string_view bytes, const std::string& source);
PointCloud parse_pcd_cloud(std::string_view bytes, const std::string& source);
PointCloud parse_xyz_cloud(std::string_view bytes, const std::string& source);

// Reads a file (format by extension). Throws Input when the file cannot be read.
PointCloud read_point_cloud(const std::string& path);

// Writers (3-D clouds for PLY/PCD; XYZ writes a header line "x y [z] [nx ny [nz]]"
// for 2-D clouds and none for 3-D). The *_bytes functions return the file's
// contents; write_* write it atomically.
enum class BinaryEncoding { Ascii, LittleEndian, BigEndian };
struct CloudWriteOptions {
  BinaryEncoding encoding = BinaryEncoding::LittleEndian;  // PCD binary is always little endian
  bool float32 = true;  // float (4 bytes) instead of double; PLY and PCD
};
std::string ply_cloud_bytes(const PointCloud& cloud, const CloudWriteOptions& options = {});
std::string pcd_cloud_bytes(const PointCloud& cloud, const CloudWriteOptions& options = {});
std::string xyz_cloud_bytes(const PointCloud& cloud);
void write_point_cloud(const std::string& path, const PointCloud& cloud, const CloudWriteOptions& options = {});

// ---- Voxel-grid downsampling: one point per occupied voxel of side voxel_size
// (aligned at the origin), the mean of its points; the normal is the
// normalised mean of its normals (the first point's normal when they cancel).
// Output order: voxels sorted by their integer index (deterministic).
PointCloud voxel_downsample(const PointCloud& cloud, double voxel_size);

// ---- Normal estimation (PCA over the k nearest neighbours, nanoflann k-d tree):
// the normal at p is the eigenvector of the smallest eigenvalue of the
// neighbourhood's covariance. Orientation:
//  - Viewpoint: each normal turned towards `viewpoint` (a sensor's position;
//    right for a single depth view);
//  - SpanningTree: Hoppe et al. (1992): propagate along a minimum spanning tree
//    of the k-nearest-neighbour graph with weights 1 - |n_i . n_j|, from the point
//    with the largest last coordinate, whose normal is turned to point that way
//    (outward on a closed surface). Components that the graph does not connect
//    start afresh the same way.
struct NormalEstimationOptions {
  int neighbours = 12;  // k (including the point itself), >= dim
  enum class Orientation { SpanningTree, Viewpoint } orientation = Orientation::SpanningTree;
  Eigen::VectorXd viewpoint;  // dim; for Viewpoint
};
struct NormalEstimationReport {
  Eigen::Index flipped = 0;     // normals turned by the orientation step
  Eigen::Index components = 0;  // spanning-tree components (SpanningTree)
};
Eigen::MatrixXd estimate_normals(const Eigen::MatrixXd& points, const NormalEstimationOptions& options = {},
                                 NormalEstimationReport* report = nullptr);

// ---- Cloud -> training set.
//  OffSurface: Carr et al. (2001): each surface point p gets f(p) = 0, and two
//    off-surface points p +- eps n with f = +-eps (outside / inside). When the
//    nearest cloud point to p +- eps n is not p (a thin part or high curvature),
//    eps is halved for that point until it is (up to 8 times, then the point
//    gets no off-surface pair); the report counts those.
//  Gradients: the normals are gradient observations of f at the surface points
//    (TrainingData grad_X/grad/grad_noise_var), values f = 0 there.
//  SurfaceOnly: just f = 0 (no normals needed).
struct CloudTrainingOptions {
  enum class NormalUse { OffSurface, Gradients, SurfaceOnly } normal_use = NormalUse::OffSurface;
  double offset = -1.0;              // eps; negative: 1% of the bounding-box diagonal
  double surface_noise_std = -1.0;   // sigma of f = 0; negative: 0.1% of the bounding-box diagonal
  double offset_noise_std = -1.0;    // sigma of f = +-eps; negative: same as the surface's
  double gradient_noise_std = 0.1;   // per component, Gradients
  double voxel_size = 0.0;           // > 0: voxel_downsample first; 0: keep every point
  bool estimate_missing_normals = true;  // false: a cloud without normals is an error (unless SurfaceOnly)
  NormalEstimationOptions estimation;
};

struct CloudTrainingReport {
  Eigen::Index input_points = 0, used_points = 0;
  double voxel_size = 0.0;  // 0: every point kept
  bool normals_estimated = false;
  NormalEstimationReport estimation;
  double offset = 0.0;                    // eps used
  Eigen::Index offsets_shrunk = 0, offsets_dropped = 0;
  std::string summary() const;            // one line: which downsampling / normals / offsets were applied
};

gp::TrainingData cloud_to_training(const PointCloud& cloud, const CloudTrainingOptions& options = {},
                                   CloudTrainingReport* report = nullptr);

}  // namespace gpis::inputs
