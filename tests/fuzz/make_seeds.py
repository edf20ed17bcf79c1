#!/usr/bin/env python3
"""Write the libFuzzer seed corpora: small valid inputs of every format (and a
few near-misses), generated here so nothing is copied from ../shared.
Usage: make_seeds.py OUTDIR   ->  OUTDIR/<target>/<name> for every fuzz target."""
import json
import math
import os
import struct
import sys


def write(root, target, name, data):
    d = os.path.join(root, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def circle_rows(n, dim=2):
    """Signed distance to a unit circle/sphere at n points on two rings."""
    rows = []
    for k in range(n):
        t = 2 * math.pi * k / n
        r = 0.5 if k % 2 else 1.5
        p = [r * math.cos(t), r * math.sin(t)] + ([0.25 * (k % 3 - 1)] if dim == 3 else [])
        rad = math.sqrt(sum(c * c for c in p))
        normal = [c / rad for c in p]
        rows.append((p, rad - 1.0, normal))
    return rows


def csv_seeds(root):
    for target in ("fuzz_csv_training", "fuzz_csv_points"):
        rows = circle_rows(8)
        write(root, target, "2d_noise_normals.csv",
              "x,y,tsdf,noise,nx,ny\n" + "".join(
                  f"{p[0]:.6g},{p[1]:.6g},{v:.6g},0.01,{n[0]:.4g},{n[1]:.4g}\n" for p, v, n in rows))
        rows3 = circle_rows(6, 3)
        write(root, target, "3d_sdf.csv",
              "# comment line\nX,Y,Z,sdf,noise\n\n" + "".join(
                  f"{p[0]:.6g},{p[1]:.6g},{p[2]:.6g},{v:.6g},0.02\n" for p, v, n in rows3))
        write(root, target, "2d_reordered.csv", "f,y,x\n0,1,2\n1,2,3\n-1,0.5,0.25\n")
        write(root, target, "points.csv", "x,y,z\n0,0,0\n1,1,1\n1e-3,-2e3,3.5\n")
        write(root, target, "bad_number.csv", "x,y,f,noise\n1,2,abc,0.1\n1,nan,3,inf\n")
        write(root, target, "ragged.csv", "x,y,f\n1,2\n1,2,3,4\n")


def model_seeds(root):
    rows = circle_rows(6)
    def model(kernel, ard, log_params, mean="zero", grads=False, solver="dense"):
        n = len(rows)
        return {
            "format": "gpis-model", "version": 1, "dim": 2,
            "kernel": {"name": kernel, "ard": ard,
                       "param_names": ["log_sigma_f"] + (["log_length_0", "log_length_1"] if ard else ["log_length"]),
                       "log_params": log_params,
                       "lower_bounds": [-5.0] * len(log_params), "upper_bounds": [5.0] * len(log_params)},
            "prior_mean": {"kind": mean, "value": 0.5 if mean == "constant" else 0.0},
            "noise": {"learn": False, "scale": 1.0, "log_scale": 0.0,
                      "log_scale_lower": -5.0, "log_scale_upper": 5.0},
            "solver": {"type": solver, "jitter_initial": 1e-10, "jitter_max": 1e-6, "threads": 1,
                       "tolerance": 1e-8, "max_iterations": 100},
            "fit": {"lml": 0.0, "termination": "SUCCESS", "message": "", "jitter": 0.0,
                    "jitter_attempts": 0, "seconds": 0.0},
            "data": {"n": n, "X": [p for p, v, nn in rows], "y": [v for p, v, nn in rows],
                     "noise_var": [1e-4] * n,
                     "m": n if grads else 0,
                     "grad_X": [p for p, v, nn in rows] if grads else [],
                     "grad": [nn for p, v, nn in rows] if grads else [],
                     "grad_noise_var": [0.01] * n if grads else []},
            "optimizer": None,
        }
    write(root, "fuzz_model_json", "se_iso.json", json.dumps(model("se", False, [0.0, 0.0]), indent=1))
    write(root, "fuzz_model_json", "matern52_ard_grad.json",
          json.dumps(model("matern52", True, [0.0, 0.1, -0.1], "constant", True)))
    write(root, "fuzz_model_json", "wendland2.json", json.dumps(model("wendland2", False, [0.0, 1.0], "max_observed")))
    m = model("se", False, [0.0, 0.0])
    m["optimizer"] = {"best": 0, "starts": [{"initial": [0.0, 0.0], "final": [0.1, 0.1], "lml": -3.0,
                                             "evaluations": 10, "nlopt_result": 4, "status": "ok", "ok": True}]}
    write(root, "fuzz_model_json", "se_with_optimizer.json", json.dumps(m))
    write(root, "fuzz_model_json", "empty_object.json", "{}")


def grid_values(nx, ny, nz=1):
    return [math.hypot(i - nx / 2, j - ny / 2) + 0.1 * k - nx / 4
            for k in range(nz) for j in range(ny) for i in range(nx)]


def text_grid_seeds(root):
    v = grid_values(5, 4)
    write(root, "fuzz_text_grid", "2d.grid",
          "# seed\ngpis-grid 1\ndim 2\nsize 5 4\norigin 1 1\nspacing 1 1\nvalues\n" +
          "\n".join(" ".join(f"{x:.4g}" for x in v[r * 5:(r + 1) * 5]) for r in range(4)) + "\n")
    v3 = grid_values(3, 3, 2)
    write(root, "fuzz_text_grid", "3d.grid",
          "gpis-grid 1\nspacing 0.5 0.5 0.25\ndim 3\nsize 3 3 2\nvalues " + " ".join(f"{x:.5g}" for x in v3) + "\n")
    write(root, "fuzz_text_grid", "short.grid", "gpis-grid 1\ndim 2\nsize 2 2\nvalues 1 2 3\n")


def npy_bytes(shape, values, dtype="<f8", fortran=False, version=1):
    header = "{'descr': '%s', 'fortran_order': %s, 'shape': (%s), }" % (
        dtype, "True" if fortran else "False", ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else ""))
    len_size = 2 if version == 1 else 4
    total = 6 + 2 + len_size + len(header) + 1
    header += " " * ((64 - total % 64) % 64) + "\n"
    fmt = "<H" if version == 1 else "<I"
    out = b"\x93NUMPY" + bytes([version, 0]) + struct.pack(fmt, len(header)) + header.encode("latin1")
    code = "d" if dtype == "<f8" else "f"
    return out + struct.pack("<%d%s" % (len(values), code), *values)


def npy_seeds(root):
    write(root, "fuzz_npy", "2d_f8.npy", npy_bytes((4, 5), grid_values(5, 4)))
    write(root, "fuzz_npy", "2d_f4_fortran.npy", npy_bytes((3, 2), grid_values(2, 3), "<f4", True))
    write(root, "fuzz_npy", "3d_v2.npy", npy_bytes((2, 3, 3), grid_values(3, 3, 2), version=2))
    write(root, "fuzz_npy", "3d_v3.npy", npy_bytes((2, 2, 2), grid_values(2, 2, 2), version=3))
    write(root, "fuzz_npy", "truncated.npy", npy_bytes((4, 5), grid_values(5, 4))[:-9])


def cloud_mesh_seeds(root):
    pts = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    nrm = [(-1, -1, -1), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    ply_head = "ply\nformat %s 1.0\ncomment seed\nelement vertex 4\n"
    vert_props = "property float x\nproperty float y\nproperty float z\n"
    normal_props = "property float nx\nproperty float ny\nproperty float nz\n"
    face_props = "element face 4\nproperty list uchar int vertex_indices\n"
    t = "fuzz_point_cloud"
    write(root, t, "ascii.ply", ply_head % "ascii" + vert_props + normal_props + "end_header\n" +
          "".join("%g %g %g %g %g %g\n" % (p + n) for p, n in zip(pts, nrm)))
    body = b"".join(struct.pack("<6f", *(p + n)) for p, n in zip(pts, nrm))
    write(root, t, "binary_le.ply", (ply_head % "binary_little_endian" + vert_props + normal_props + "end_header\n").encode() + body)
    body_be = b"".join(struct.pack(">3d", *p) for p in pts)
    write(root, t, "binary_be_double.ply", (ply_head % "binary_big_endian" +
          "property double x\nproperty double y\nproperty double z\nend_header\n").encode() + body_be)
    pcd = ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z normal_x normal_y normal_z\nSIZE 4 4 4 4 4 4\nTYPE F F F F F F\n"
           "COUNT 1 1 1 1 1 1\nWIDTH 4\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA %s\n")
    write(root, t, "ascii.pcd", pcd % "ascii" + "".join("%g %g %g %g %g %g\n" % (p + n) for p, n in zip(pts, nrm)))
    write(root, t, "binary.pcd", (pcd % "binary").encode() + body)
    write(root, t, "cloud.xyz", "# x y z nx ny nz\n" + "".join("%g %g %g %g %g %g\n" % (p + n) for p, n in zip(pts, nrm)))
    write(root, t, "cloud2d.csv", "x,y,nx,ny\n0,1,0,1\n1,0,1,0\n-1,0,-1,0\n")
    t = "fuzz_mesh"
    write(root, t, "tetra.obj", "# seed\no tetra\n" + "".join("v %g %g %g\n" % p for p in pts) +
          "vn 0 0 1\n" + "".join("f %d/%d/1 %d//1 %d\n" % (a + 1, a + 1, b + 1, c + 1) for a, b, c in faces) +
          "f 1 2 3 4\nf -1 -2 -3\n")
    def normal(a, b, c):
        u = [pts[b][i] - pts[a][i] for i in range(3)]
        v = [pts[c][i] - pts[a][i] for i in range(3)]
        return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    write(root, t, "tetra_ascii.stl", "solid tetra\n" + "".join(
        "facet normal %g %g %g\n outer loop\n" % normal(*f) + "".join("  vertex %g %g %g\n" % pts[i] for i in f) +
        " endloop\nendfacet\n" for f in faces) + "endsolid tetra\n")
    stl = b"seed binary stl".ljust(80, b" ") + struct.pack("<I", len(faces)) + b"".join(
        struct.pack("<12fH", *(normal(*f) + pts[f[0]] + pts[f[1]] + pts[f[2]]), 0) for f in faces)
    write(root, t, "tetra_binary.stl", stl)
    write(root, t, "tetra_ascii.ply", ply_head % "ascii" + vert_props + face_props + "end_header\n" +
          "".join("%g %g %g\n" % p for p in pts) + "".join("3 %d %d %d\n" % f for f in faces) + "4 0 1 2 3\n".replace("4 0 1 2 3\n", ""))
    write(root, t, "tetra_binary.ply", (ply_head % "binary_little_endian" + vert_props + face_props + "end_header\n").encode() +
          b"".join(struct.pack("<3f", *p) for p in pts) + b"".join(struct.pack("<B3i", 3, *f) for f in faces))


def batch_seeds(root):
    grasp = {"friction": 0.5, "workspace": {"lower": [1, 1], "upper": [25, 25]}, "points_per_line": 30,
             "contacts": [{"start": [1, 12.7], "direction": [1, 0]}, {"start": [25, 12.7], "direction": [-1, 0]}]}
    write(root, "fuzz_grasp_json", "two_contacts.json", json.dumps(grasp, indent=1))
    g3 = {"friction": 0.3, "workspace": {"lower": [0, 0, 0], "upper": [1, 1, 1]},
          "contacts": [{"start": [0, 0.5, 0.5], "direction": [1, 0, 0]}, {"start": [1, 0.5, 0.5], "direction": [-1, 0, 0]},
                       {"start": [0.5, 0, 0.5], "direction": [0, 1, 0]}]}
    write(root, "fuzz_grasp_json", "three_contacts_3d.json", json.dumps(g3))
    write(root, "fuzz_grasp_json", "no_contacts.json", '{"friction": 0.5, "contacts": []}')
    manifest = {"settings": {"samples": 10, "seed": 2, "restarts": 0, "friction": 0.4, "miss_quality": -1,
                             "confidence": 0.9, "solver": {"type": "sor", "inducing": 20, "selection": "greedy"}},
                "objects": ["marker", {"name": "tape", "id": "t"}, {"data": "a/b.csv", "grasps": [{"file": "g.json"}]}],
                "grasps": ["default", {"grasp": grasp, "id": "inline"}, {"candidates": 3, "seed": 4, "points": 12}]}
    write(root, "fuzz_manifest", "full.json", json.dumps(manifest, indent=1))
    write(root, "fuzz_manifest", "minimal.json", '{"objects": ["circle"]}')
    keys = ["circle/default", "circle/candidates#0", "circle/candidates#2", "marker/candidates#1"]
    lines = "".join(json.dumps({"item": i, "key": k, "outcome": "done"}) + "\n" for i, k in enumerate(keys))
    write(root, "fuzz_batch_results", "four_lines.jsonl", lines)
    write(root, "fuzz_batch_results", "partial_last_line.jsonl", lines + '{"key": "marker/def')
    write(root, "fuzz_batch_results", "foreign_key.jsonl", '{"key": "other/default"}\n')


def wrench_seeds(root):
    """fuzz_wrench_set: one byte (dimension - 3), then the wrenches' doubles column by column."""
    def pack(dim, columns):
        return bytes([dim - 3]) + struct.pack("<%dd" % (dim * len(columns)), *[x for c in columns for x in c])
    for dim in (3, 6):
        cross = [[(1.0 if i == j else 0.0) * s for i in range(dim)] for j in range(dim) for s in (1.0, -1.0)]
        write(root, "fuzz_wrench_set", "cross_%dd.bin" % dim, pack(dim, cross))
    # A 3-D grasp: contacts at +-x and +-y on the unit sphere, inward normals, tau 0.5, 8 cone edges.
    columns = []
    for c in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0)):
        n = [-x for x in c]
        t1 = (0.0, 0.0, 1.0)
        t2 = (n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2], n[0] * t1[1] - n[1] * t1[0])
        for e in range(8):
            a = 2 * math.pi * e / 8
            f = [n[i] + 0.5 * (math.cos(a) * t1[i] + math.sin(a) * t2[i]) for i in range(3)]
            torque = (c[1] * f[2] - c[2] * f[1], c[2] * f[0] - c[0] * f[2], c[0] * f[1] - c[1] * f[0])
            columns.append(f + list(torque))
    write(root, "fuzz_wrench_set", "grasp_4_contacts.bin", pack(6, columns))


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: make_seeds.py OUTDIR")
    root = sys.argv[1]
    csv_seeds(root)
    model_seeds(root)
    text_grid_seeds(root)
    npy_seeds(root)
    cloud_mesh_seeds(root)
    batch_seeds(root)
    wrench_seeds(root)


if __name__ == "__main__":
    main()
