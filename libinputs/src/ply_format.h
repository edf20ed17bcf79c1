#pragma once
// Internal: the PLY parser shared by the point-cloud and mesh readers. It reads
// every element (so elements before "vertex" and after it are skipped whatever
// their layout) and keeps the vertex positions, the vertex normals when present,
// and the faces (element "face", list property vertex_indices / vertex_index).
#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

namespace gpis::inputs::detail {

struct PlyContents {
  Eigen::MatrixXd points;   // 3 x n
  Eigen::MatrixXd normals;  // 3 x n or 3 x 0
  bool has_face_element = false;
  std::vector<long long> face_offsets{0};  // face f has indices [face_offsets[f], face_offsets[f+1])
  std::vector<long long> face_indices;
};

// Throws gpis::Error (Input) "source:line: ..." / "source: byte N: ...".
// Coordinates are checked finite, normals finite and of non-zero length (and
// normalised), each error naming the vertex's line or byte offset.
PlyContents parse_ply(std::string_view bytes, const std::string& source, bool want_faces);

}  // namespace gpis::inputs::detail
