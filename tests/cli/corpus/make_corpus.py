#!/usr/bin/env python3
"""Writes the bad-input corpus files next to this script (run once; the files
are committed). manifest.tsv lists what each case runs and expects."""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def w(name, data):
    with open(os.path.join(HERE, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


GOOD = "x,y,f,noise\n0,0,1,0.01\n1,0,0,0.01\n0,1,-1,0.02\n2,2,0.5,0.01\n"
# ---- training CSV
w("good.csv", GOOD)
w("empty.csv", "")
w("header_only.csv", "x,y,f,noise\n")
w("comments_only.csv", "# nothing but comments\n\n# here\n")
w("missing_y.csv", "x,f,noise\n1,2,0.1\n")
w("no_value_column.csv", "x,y,noise\n1,2,0.1\n")
w("two_value_columns.csv", "x,y,f,sdf,noise\n1,2,0,0,0.1\n")
w("duplicate_column.csv", "x,x,y,f,noise\n1,1,2,0,0.1\n")
w("nan_value.csv", "x,y,f,noise\n1,2,nan,0.1\n")
w("inf_coordinate.csv", "x,y,f,noise\n1,2,0,0.1\n1,inf,0,0.1\n")
w("neg_inf_noise.csv", "x,y,f,noise\n1,2,0,-inf\n")
w("overflow_number.csv", "x,y,f,noise\n1e400,2,0,0.1\n")
w("non_numeric.csv", "x,y,f,noise\n1,2,0,0.1\n1,2,zero,0.1\n")
w("short_row.csv", "x,y,f,noise\n1,2,0,0.1\n1,2\n")
w("long_row.csv", "x,y,f,noise\n1,2,0,0.1,7,8\n")
w("zero_noise.csv", "x,y,f,noise\n1,2,0,0\n")
w("binary_garbage.csv", bytes(range(256)) * 4)
w("normals_missing_nz.csv", "x,y,z,f,noise,nx,ny\n0,0,0,1,0.1,1,0\n")
w("nan_normal.csv", "x,y,f,noise,nx,ny\n0,0,1,0.1,nan,0\n1,1,0,0.1,1,0\n")
# Duplicate points with tiny noise: singular without jitter (Numerical).
w("duplicates.csv", "x,y,f\n0,0,1\n0,0,1\n0,0,-1\n1,1,0\n")
# ---- query CSV
w("query_nan.csv", "x,y\n0,0\n1,NaN\n")
w("query_missing_y.csv", "x,z\n0,0\n")
w("query_text.csv", "x,y\n0,abc\n")
# ---- model JSON (predict); the valid model is written by the test with gpis fit
w("model_not_json.json", '{"format": ')
w("model_array.json", "[1, 2, 3]")
w("model_wrong_format.json", '{"format": "other", "version": 1, "dim": 2}')
w("model_version2.json", '{"format": "gpis-model", "version": 2, "dim": 2}')
w("model_dim4.json", '{"format": "gpis-model", "version": 1, "dim": 4}')
w("model_overflow.json", '{"format": "gpis-model", "version": 1, "dim": 1e4386}')
w("model_empty.json", "")
# ---- text grids (library reader)
w("grid_empty.grid", "")
w("grid_no_magic.grid", "dim 2\nsize 2 2\nvalues\n1 2 3 4\n")
w("grid_dim4.grid", "gpis-grid 1\ndim 4\nsize 2 2 2 2\nvalues\n1\n")
w("grid_size_zero.grid", "gpis-grid 1\ndim 2\nsize 0 2\nvalues\n")
w("grid_absurd_size.grid", "gpis-grid 1\ndim 3\nsize 100000 100000 100000\nvalues\n1 2 3\n")
w("grid_short.grid", "gpis-grid 1\ndim 2\nsize 2 2\nvalues\n1 2 3\n")
w("grid_nan.grid", "gpis-grid 1\ndim 2\nsize 2 2\nvalues\n1 nan 3 4\n")
w("grid_negative_spacing.grid", "gpis-grid 1\ndim 2\nsize 2 2\nspacing 1 -1\nvalues\n1 2 3 4\n")


# ---- npy (library reader)
def npy(descr, shape, payload, fortran=False, version=1):
    header = "{'descr': '%s', 'fortran_order': %s, 'shape': %s, }" % (descr, "True" if fortran else "False", shape)
    total = 6 + 2 + (2 if version == 1 else 4) + len(header) + 1
    header += " " * ((64 - total % 64) % 64) + "\n"
    size = struct.pack("<H" if version == 1 else "<I", len(header))
    return b"\x93NUMPY" + bytes([version, 0]) + size + header.encode() + payload


w("npy_empty.npy", b"")
w("npy_bad_magic.npy", b"PK\x03\x04 not numpy at all" + bytes(64))
w("npy_int_dtype.npy", npy("<i4", "(2, 2)", struct.pack("<4i", 1, 2, 3, 4)))
w("npy_truncated.npy", npy("<f8", "(2, 2)", struct.pack("<3d", 1, 2, 3)))
w("npy_absurd_shape.npy", npy("<f8", "(1000000, 1000000)", struct.pack("<4d", 1, 2, 3, 4)))
w("npy_nan.npy", npy("<f8", "(2, 2)", struct.pack("<4d", 1, float("nan"), 3, 4)))
w("npy_1d.npy", npy("<f8", "(4,)", struct.pack("<4d", 1, 2, 3, 4)))
w("npy_version9.npy", b"\x93NUMPY\x09\x00" + bytes(100))
# ---- point clouds (library reader)
w("cloud_absurd_count.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n"
  "property float x\nproperty float y\nproperty float z\nend_header\n" + "\0" * 24)
w("cloud_nan.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
  "end_header\n0 0 0\n1 nan 0\n")
w("cloud_zero_normal.xyz", "0 0 0 0 0 0\n1 0 0 1 0 0\n")
w("cloud_truncated.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\n"
  "POINTS 3\nDATA binary\n" + "\0" * 20)
w("cloud_empty.ply", "")
# ---- meshes (library reader)
w("mesh_bad_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
w("mesh_truncated.stl", b"binary stl".ljust(80, b" ") + struct.pack("<I", 1000) + bytes(100))
w("mesh_nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n")
# ---- batch manifests (gpis batch)
w("batch_not_json.json", '{"objects": ["marker",]')
w("batch_no_objects.json", '{"grasps": ["default"]}')
w("batch_empty_objects.json", '{"objects": []}')
w("batch_unknown_key.json", '{"objects": ["marker"], "setings": {}}')
w("batch_unknown_setting.json", '{"objects": ["marker"], "settings": {"sample": 10}}')
w("batch_negative_samples.json", '{"objects": ["marker"], "settings": {"samples": -5}}')
w("batch_nan_friction.json", '{"objects": ["marker"], "settings": {"friction": "nan"}}')
w("batch_duplicate_object.json", '{"objects": ["marker", {"name": "marker"}]}')
w("batch_name_and_data.json", '{"objects": [{"name": "marker", "data": "x.csv"}]}')
w("batch_unknown_grasp_name.json", '{"objects": ["marker"], "grasps": ["antipodal"]}')
w("batch_two_grasp_kinds.json", '{"objects": ["marker"], "grasps": [{"file": "g.json", "candidates": 3}]}')
w("batch_zero_candidates.json", '{"objects": ["marker"], "grasps": [{"candidates": 0}]}')
w("batch_duplicate_grasp.json", '{"objects": ["marker"], "grasps": ["default", "default"]}')
w("batch_good.json", '{"settings": {"samples": 0}, "objects": ["marker"]}')
