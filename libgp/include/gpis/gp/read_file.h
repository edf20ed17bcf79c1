#pragma once
// Whole-file reads for every input parser (model files, grasp files, manifests, meshes, grids, ...).
#include <string>

namespace gpis::gp {

// The file's bytes. Throws gpis::Error (Input): "PATH: cannot open the WHAT: <reason>" when it
// cannot be opened (missing, a directory, no permission), "PATH: read error in the WHAT" when
// reading fails part-way.
std::string read_file(const std::string& path, const std::string& what = "file");

}  // namespace gpis::gp
