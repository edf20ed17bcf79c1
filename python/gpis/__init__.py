"""gpis: Gaussian Process Implicit Surfaces and grasp quality under shape uncertainty.

numpy arrays in and out: points are arrays of shape (n, d). The calls bind the C++ library
(libgp, libgrasp, libinputs, libpipeline); see docs/python.md for the API and a worked session.

  gp = gpis.fit_object("marker", seed=1)                  # or gpis.GaussianProcess(X, y, noise)
  mean, var = gp.predict(Q)
  d = gpis.contact_distribution(gp, start=[1, 12.7], direction=[1, 0])
  report = gpis.evaluate_grasp(gp, gpis.default_grasp(gp), samples=200)
  best = gpis.rank(gp, 50, by="ql")

Errors are gpis.UsageError, gpis.InputError, gpis.NumericalError and gpis.IoError (base
gpis.Error). Long calls release the GIL; fit(), optimize(), fit_object(), evaluate_grasp() and
rank() stop on Ctrl-C.
"""
import os as _os

# libgomp reads this when it is loaded (with _native, below). Its default lets the kernel
# assembly's OpenMP workers spin after each parallel loop, against OpenBLAS' threads: on the
# 2-core benchmark machine a 100-point predict() took 9 ms instead of 0.24 ms, a 10-point fit
# 15 ms instead of 0.11 ms (docs/benchmarks.md, issue 18). A value the user set is kept.
_os.environ.setdefault("OMP_WAIT_POLICY", "passive")

from .errors import Error, UsageError, InputError, NumericalError, IoError, GpisWarning
from ._native import (
    GaussianProcess,
    load_model,
    fit_object,
    contact_distribution,
    expected_center_of_mass,
    ferrari_canny,
    lipschitz_bound,
    default_grasp,
    evaluate_grasp,
    antipodal_candidates,
    rank,
    objects,
    signed_distance,
    render_tsdf,
    render_depth,
    read_point_cloud,
    write_point_cloud,
    cloud_to_training,
    read_mesh,
    read_training_csv,
    keep_freed_memory_for_reuse,
    SOLVERS,
    KERNELS,
    DEFAULT_SOLVER,
)

__version__ = "0.1.0"


def normal_distribution(gp, start, direction, workspace=None, **options):
    """The inward contact normal at the first crossing along a line of action (the conditional
    normals pass, binned on S^1/S^2), with n_bar, E|n - n_bar| and the mean resultant length: the
    'normals' and 'normal_parameters' of contact_distribution, which computes them in the same
    pass as the contact distribution (the options and their library defaults:
    help(gpis.contact_distribution)). Empty when the line certainly misses."""
    d = contact_distribution(gp, start, direction, workspace, **options)
    return {k: d[k] for k in ("has_contact", "normals", "normal_parameters") if k in d}


def without_timings(report):
    """A copy of a report (or of anything holding reports) without its timing fields (keys ending
    in "_seconds"), as pipeline::without_timings: what remains is identical for the same inputs
    and seed."""
    if isinstance(report, dict):
        return {k: without_timings(v) for k, v in report.items() if not k.endswith("_seconds")}
    if isinstance(report, list):
        return [without_timings(v) for v in report]
    return report


__all__ = [
    "Error", "UsageError", "InputError", "NumericalError", "IoError", "GpisWarning",
    "GaussianProcess", "load_model", "fit_object",
    "contact_distribution", "normal_distribution", "expected_center_of_mass", "ferrari_canny", "lipschitz_bound",
    "default_grasp", "evaluate_grasp", "antipodal_candidates", "rank", "without_timings",
    "objects", "signed_distance", "render_tsdf", "render_depth", "read_point_cloud",
    "write_point_cloud", "cloud_to_training", "read_mesh", "read_training_csv",
    "keep_freed_memory_for_reuse", "SOLVERS", "KERNELS", "DEFAULT_SOLVER",
]
