#!/usr/bin/env python3
"""A point-cloud file to a ranked list of grasps, with the gpis Python module (docs/python.md).

  PYTHONPATH=build/python /usr/bin/python3 examples/grasp_from_cloud.py CLOUD [options]

CLOUD is a .ply/.pcd/.xyz/.csv point cloud (normals optional: estimated when missing). The cloud
becomes a GPIS training set (f = 0 on the points, f = +-eps at p +- eps n; gpis.cloud_to_training),
the GPIS is fitted by multi-start LML, and candidate grasps are ranked by Q_l = Q(g_bar) - b (or
--by): in 2-D `--candidates` seeded antipodal pairs; in 3-D two antipodal pairs (along u and
its perpendicular in the x-y plane) through the object's centre for `--candidates` angles.

Example (a simulated depth view of the bundled marker, 2-D):
  python3 -c "import gpis; v = gpis.render_depth('marker', seed=1); \\
              gpis.write_point_cloud('marker.xyz', v['true_hits'], v['surface_normals'])"
  python3 examples/grasp_from_cloud.py marker.xyz --candidates 40 --out ranking.json
"""
import argparse
import json
import sys

import numpy as np

import gpis


def planar_pairs_3d(workspace, center, count, friction):
    """`count` 4-contact grasps: antipodal pairs along u(theta) and its perpendicular (x-y plane)."""
    lo, hi = np.asarray(workspace["lower"]), np.asarray(workspace["upper"])
    grasps = []
    for theta in np.linspace(0, np.pi / 2, count, endpoint=False):
        contacts = []
        for u in (np.array([np.cos(theta), np.sin(theta), 0.0]), np.array([-np.sin(theta), np.cos(theta), 0.0])):
            for d in (u, -u):
                # start where the line through the centre enters the box, just inside it
                with np.errstate(divide="ignore"):
                    t = np.min(np.where(d > 0, (center - lo) / d, np.where(d < 0, (center - hi) / d, np.inf)))
                contacts.append({"start": (center - (1 - 1e-6) * t * d).tolist(), "direction": d.tolist()})
        grasps.append({"friction": friction, "workspace": {"lower": lo.tolist(), "upper": hi.tolist()},
                       "contacts": contacts})
    return grasps


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("cloud")
    p.add_argument("--candidates", type=int, default=40, help="2-D: antipodal candidates; 3-D: angles")
    p.add_argument("--by", default="ql", help="ql, qloc, eq or pfc (see help(gpis.rank))")
    p.add_argument("--best", type=int, default=5)
    p.add_argument("--friction", type=float, default=0.5)
    p.add_argument("--voxel", type=float, default=0.0, help="voxel downsampling size (0: every point)")
    p.add_argument("--restarts", type=int, default=2)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", help="write the ranking as JSON")
    a = p.parse_args(argv)

    cloud = gpis.read_point_cloud(a.cloud)
    train = gpis.cloud_to_training(cloud["points"], cloud["normals"], voxel_size=a.voxel)
    X = train["X"]
    dim = X.shape[1]
    lo, hi = X.min(axis=0), X.max(axis=0)
    margin = 0.15 * (hi - lo).max()
    workspace = {"lower": lo - margin, "upper": hi + margin}
    print(f"{a.cloud}: {cloud['points'].shape[0]} points, {dim}-D; {train['summary']}")
    theta = np.log(np.r_[1.0, np.full(dim, (hi - lo).max() / 8)])  # length scales started at 1/8 of the box
    gp = gpis.GaussianProcess(X, train["y"], train["noise"], log_params=theta, workspace=workspace, name=a.cloud)
    fit = gp.optimize(restarts=a.restarts, seed=a.seed, threads=a.threads)
    print(f"fit: {gp.n} observations, LML {fit['best_lml']:.2f}, "
          + ", ".join(f"{n} = {v:.3g}" for n, v in zip(gp.param_names, gp.log_params)))
    if dim == 2:
        candidates = a.candidates
    else:
        center = gpis.expected_center_of_mass(gp, resolution=10, samples=0)["mean"]
        candidates = planar_pairs_3d(gp.workspace, center, a.candidates, a.friction)
    ranked = gpis.rank(gp, candidates, by=a.by, threads=a.threads, seed=a.seed, friction=a.friction,
                       points=25 if dim == 2 else None)
    for i, r in enumerate(ranked[:a.best]):
        lines = r["grasp"]["contacts"]
        print(f"#{i + 1} candidate {r['index']}: score {r['score']:.4f}, Q(g_bar) {r['expected_quality']:.4f}, "
              f"b {r['bound']:.4f}, P(miss) <= {r['p_miss_max']:.3g}, first line from "
              f"{np.round(lines[0]['start'], 3).tolist()} along {np.round(lines[0]['direction'], 3).tolist()}")
    if a.out:
        with open(a.out, "w") as f:
            json.dump([{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items()} for r in ranked],
                      f, indent=1, default=lambda x: x.tolist())
        print(f"ranking: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
