#pragma once
// A batch manifest (JSON): objects × grasps, and the settings of every item. Schema:
//   {
//     "settings": {"samples": 200, "seed": 1, "restarts": 1, "friction": 0.5,
//                  "miss_quality": -1, "confidence": 0.99,
//                  "kernel": "auto" | "se" | "wendland2" | ...,  // auto: see pipeline::choose_fit
//                  "solver": "auto" | "dense" | {"type": "sor", "inducing": 200, "selection": "greedy",
//                                       "variance": "fitc", "tolerance": 1e-8, "max_iterations": 1000,
//                                       "preconditioner": "pivchol", "preconditioner_rank": 100,
//                                       "probes": 16}},                  // all optional
//     "objects": [ "marker",                                         // a bundled name
//                  {"name": "tape", "id": "tape-a"},                 // id: optional, unique
//                  {"data": "scans/mug.csv", "grasps": [...]} ],     // a CSV; own grasp list
//     "grasps": [ "default",                                         // antipodal pair along x
//                 {"file": "pinch.json"},                            // a grasp file
//                 {"grasp": {...grasp file schema...}, "id": "wide"},// inline
//                 {"candidates": 20, "seed": 3, "points": 25} ]      // generated antipodal
//   Generated candidates: 2-D antipodal line pairs; 3-D parallel jaws from the antipodal sampler
//   on the mean surface (jaw_candidates.h), with optional "jaw_width" (> 0; default half the
//   workspace extent) and "patch_radius" (>= 0; default 1% of it). When the sampler finds fewer
//   than the count, the missing items have "outcome": "no_candidate" (not a failure).
//   }
// "grasps" is the list of every object without its own; absent, it is ["default"]. Relative
// paths are relative to the manifest's folder. An item is one (object, grasp), or one
// generated candidate; its key "<object id>/<grasp id>" (and "#k" for candidate k) names
// it in the results. Items are numbered object by object, in manifest order.
//
// The manifest's structure is checked here (Input errors "MANIFEST: objects[2]: ..."); files
// it names are read when their item runs, so a missing one fails that item only.
#include <cstdint>
#include <string>
#include <vector>

#include "gpis/pipeline/grasp_job.h"
#include "gpis/pipeline/object_fit.h"

namespace gpis::pipeline {

struct BatchSettings {
  GraspJobOptions job;  // samples, seed, miss_quality, confidence
  double friction = 0.5;  // of "default" and generated grasps
  // Every object's fit: restarts, solver, kernel, resolution, views, prior_mean and bin (the seed is
  // job.seed; the batch fits on one thread per worker).
  FitSettings fit;
};

struct GraspEntry {
  enum class Kind { Default, File, Inline, Candidates };
  Kind kind = Kind::Default;
  std::string id = "default";
  std::string path;         // File: resolved path
  std::string text;         // Inline: the grasp's JSON
  int count = 0;            // Candidates
  std::uint64_t seed = 1;   // Candidates
  int points = 0;           // Candidates: points per line (0: grasp::set_candidate_points' default)
  double jaw_width = 0.0;      // Candidates, 3-D: 0 = default
  double patch_radius = -1.0;  // Candidates, 3-D: < 0 = default
};

struct ObjectEntry {
  std::string id;
  ObjectSource source;
  std::vector<GraspEntry> grasps;
};

struct Item {
  std::size_t object = 0;  // index in Manifest::objects
  std::size_t grasp = 0;   // index in the object's grasps
  int candidate = -1;      // for Candidates entries
  std::string key;
};

struct Manifest {
  std::string path;
  BatchSettings settings;
  std::vector<ObjectEntry> objects;
  std::vector<Item> items;                              // every item, in order
  std::vector<std::vector<std::size_t>> object_items;   // per object, its item indices
};

// `source` names the manifest in messages and its folder resolves relative paths.
Manifest parse_manifest(const std::string& text, const std::string& source);
Manifest read_manifest(const std::string& path);

}  // namespace gpis::pipeline
