"""The GaussianProcess API and the grasp stages on small problems (each test well under a second)."""
import re

import numpy as np
import pytest

import gpis
from conftest import toy_data


def test_param_names_log_params_and_refit(toy_gp):
    assert toy_gp.param_names == ["log_sigma_f", "log_length_0", "log_length_1"]
    theta = toy_gp.log_params
    assert isinstance(theta, np.ndarray) and theta.shape == (3,)
    np.testing.assert_allclose(theta, np.log([1.0, 0.7, 0.7]))
    toy_gp.log_params = theta + 0.1
    assert not toy_gp.fitted
    with pytest.raises(gpis.UsageError, match="not fitted"):
        toy_gp.predict(np.zeros((1, 2)))
    toy_gp.fit()
    np.testing.assert_allclose(toy_gp.log_params, theta + 0.1)


def test_lml_gradient_matches_finite_differences(toy_gp):
    theta = toy_gp.log_params.copy()
    lml, grad = toy_gp.log_marginal_likelihood(gradient=True)
    assert lml == toy_gp.log_marginal_likelihood()
    h = 1e-5
    for i in range(len(theta)):
        vals = []
        for s in (+1, -1):
            t = theta.copy()
            t[i] += s * h
            toy_gp.log_params = t
            toy_gp.fit()
            vals.append(toy_gp.log_marginal_likelihood())
        assert grad[i] == pytest.approx((vals[0] - vals[1]) / (2 * h), rel=1e-5, abs=1e-6)


def test_predict_gradient_and_joint_agree(toy_gp):
    Q = np.array([[0.3, -0.2], [1.5, 0.1], [-0.7, 0.9]])
    mean, var, g, gcov = toy_gp.predict(Q, gradient=True)
    assert mean.shape == (3,) and var.shape == (3,) and g.shape == (3, 2) and gcov.shape == (3, 2, 2)
    jm, jc = toy_gp.joint(Q)
    T = len(Q)
    assert jm.shape == (T * 3,) and jc.shape == (T * 3, T * 3)
    np.testing.assert_allclose(jm[:T], mean, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.diag(jc)[:T], var, rtol=1e-9, atol=1e-14)
    for t in range(T):
        np.testing.assert_allclose(jm[T + 2 * t:T + 2 * t + 2], g[t], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(jc[T + 2 * t:T + 2 * t + 2, T + 2 * t:T + 2 * t + 2], gcov[t], rtol=1e-9, atol=1e-12)
    # The mean gradient by central differences of the mean.
    h = 1e-6
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        fd = (toy_gp.predict(Q + e)[0] - toy_gp.predict(Q - e)[0]) / (2 * h)
        np.testing.assert_allclose(g[:, i], fd, rtol=1e-5, atol=1e-7)


def test_joint_gradients_from_is_the_full_joints_sub_block(toy_gp):
    Q = np.array([[0.3, -0.2], [1.5, 0.1], [-0.7, 0.9], [0.2, 0.4]])
    T, d, g0 = len(Q), 2, 2
    fm, fc = toy_gp.joint(Q)
    keep = list(range(T)) + [T + t * d + i for t in range(g0, T) for i in range(d)]
    jm, jc = toy_gp.joint(Q, gradients_from=g0)
    assert jm.shape == (T + (T - g0) * d,) and jc.shape == (len(keep), len(keep))
    np.testing.assert_allclose(jm, fm[keep], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(jc, fc[np.ix_(keep, keep)], rtol=1e-9, atol=1e-13)
    with pytest.raises(gpis.UsageError, match="gradients_from"):
        toy_gp.joint(Q, gradients_from=T + 1)
    with pytest.raises(gpis.UsageError, match="gradients_from needs gradient=True"):
        toy_gp.joint(Q, gradient=False, gradients_from=0)


def test_optimize_report_and_threads_do_not_matter():
    X, y = toy_data(n=40, seed=1)
    runs = []
    for threads in (1, 2):
        gp = gpis.GaussianProcess(X, y, 1e-4)
        r = gp.optimize(restarts=2, seed=3, threads=threads)
        assert len(r["starts"]) == 3 and 0 <= r["best"] < 3
        assert gp.fitted and gp.log_marginal_likelihood() == pytest.approx(r["best_lml"], rel=1e-12)
        runs.append(gp.log_params)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_add_observations_equals_a_fit_on_all_data():
    X, y = toy_data(n=50, seed=2)
    theta = np.log([1.0, 0.7, 0.7])
    a = gpis.GaussianProcess(X[:40], y[:40], 1e-4, prior_mean="zero", log_params=theta)
    a.fit()
    a.add_observations(X[40:], y[40:], 1e-4)
    b = gpis.GaussianProcess(X, y, 1e-4, prior_mean="zero", log_params=theta)
    b.fit()
    Q = np.random.default_rng(0).uniform(-2, 2, (20, 2))
    np.testing.assert_allclose(a.predict(Q)[0], b.predict(Q)[0], rtol=1e-9, atol=1e-12)
    assert a.n == 50


def test_save_load_roundtrip(tmp_path, toy_gp):
    path = tmp_path / "m.json"
    toy_gp.save(str(path))
    back = gpis.load_model(str(path))
    Q = np.random.default_rng(1).uniform(-2, 2, (10, 2))
    np.testing.assert_array_equal(back.predict(Q)[0], toy_gp.predict(Q)[0])
    assert back.param_names == toy_gp.param_names
    c = toy_gp.copy()
    np.testing.assert_array_equal(c.predict(Q)[1], toy_gp.predict(Q)[1])


def test_normals_are_gradient_observations():
    X, y = toy_data(n=30, seed=4)
    N = X / np.linalg.norm(X, axis=1, keepdims=True)
    N[::2] = 0  # zero rows: no normal there
    gp = gpis.GaussianProcess(X, y, 1e-4, normals=N, normal_noise=1e-2)
    assert gp.num_gradients == 15
    gp.fit()


def test_solvers_auto_and_named():
    X, y = toy_data(n=40, seed=5)
    assert gpis.GaussianProcess(X, y, 1e-4).solver == gpis.DEFAULT_SOLVER
    for name in gpis.SOLVERS:
        kernel = "wendland2" if name == "sparse" else "se"
        gp = gpis.GaussianProcess(X, y, 1e-4, solver=name, kernel=kernel, solver_options={"inducing": 20})
        assert gp.solver == name


def test_grasp_stages_on_a_disc():
    X, y = toy_data(n=120, seed=8)
    gp = gpis.GaussianProcess(X, y, 1e-4, prior_mean="max", log_params=np.log([1.0, 0.7, 0.7]),
                              workspace={"lower": [-2.5, -2.5], "upper": [2.5, 2.5]})
    gp.fit()
    np.testing.assert_array_equal(gp.workspace["lower"], [-2.5, -2.5])
    d = gpis.contact_distribution(gp, [-2.4, 0], [1, 0], T=40, paper_formula=False)
    p = d["contact"]["probability"]
    assert p.shape == (40,) and abs(p.sum() + d["contact"]["p_miss"] - 1) < 1e-9
    # The disc's surface is at x = -1 along this line.
    assert d["contact_parameters"]["mean"][0] == pytest.approx(-1, abs=0.1)
    assert d["normal_parameters"]["mean_direction"] == pytest.approx([1, 0], abs=0.05)
    n = gpis.normal_distribution(gp, [-2.4, 0], [1, 0], T=40, paper_formula=False)
    np.testing.assert_array_equal(n["normals"]["probability"], d["normals"]["probability"])
    assert n["normals"]["probability"].sum() == pytest.approx(1)
    # The 2-D default normals pass: the gradient given f in closed form, to its TV tolerance.
    assert n["normals"]["pass"]["integration"] == "gradient noise"
    assert n["normals"]["pass"]["points_per_shift"] >= 256
    assert n["normals"]["pass"]["tolerance_met"] == (n["normals"]["pass"]["estimated_tv"] <= 3e-3)
    com = gpis.expected_center_of_mass(gp, resolution=20, samples=50)
    assert np.linalg.norm(com["mean"]) < 0.1
    q = gpis.ferrari_canny([[-1, 0], [1, 0]], [[1, 0], [-1, 0]], [0, 0], 0.5)
    assert q["force_closure"] and q["quality"] > 0
    q2 = gpis.ferrari_canny([[-1, 0], [1, 0]], [[1, 0], [-1, 0]], [0, 0], 0.5, hull="qhull")
    assert q2["quality"] == pytest.approx(q["quality"], rel=1e-9)
    lb = gpis.lipschitz_bound([[-1, 0], [1, 0]], [[1, 0], [-1, 0]], [0, 0], 0.5, 0.05, [0.1, 0.2])
    assert lb["expected_quality"]["quality"] == pytest.approx(q["quality"])
    assert lb["lower_quality"] == pytest.approx(q["quality"] - lb["bound"])
    spec = gpis.default_grasp(gp)
    assert len(spec["contacts"]) == 2
    report = gpis.evaluate_grasp(gp, spec, samples=50, seed=2)
    assert report["object"] == "python" and report["status"] == "ok"
    ranked = gpis.rank(gp, 6, by="ql", threads=2, points=20, seed=1)
    assert len(ranked) == 6 and sorted(r["index"] for r in ranked) == list(range(6))
    valid = [r["score"] for r in ranked if r["valid"]]
    assert valid == sorted(valid, reverse=True)


def test_inputs(tmp_path):
    names = [o["name"] for o in gpis.objects()]
    assert "marker" in names and "sphere" in names
    t = gpis.render_tsdf("marker", occlude=True, seed=1)
    assert t["X"].shape[1] == 2 and t["X"].shape[0] == t["y"].shape[0] == t["noise"].shape[0]
    f = gpis.signed_distance("marker", t["X"])
    assert np.all(np.abs(np.clip(f, -1, 1) - t["y"]) < 0.5)
    v = gpis.render_depth("marker", seed=2)
    assert v["surface_points"] > 0
    path = tmp_path / "c.xyz"
    gpis.write_point_cloud(str(path), v["true_hits"], v["surface_normals"])
    c = gpis.read_point_cloud(str(path))
    np.testing.assert_allclose(c["points"], v["true_hits"], rtol=1e-6)
    train = gpis.cloud_to_training(c["points"], c["normals"])
    # f = 0 at every point, and f = +-eps at p +- eps n for those whose offsets were not dropped
    k = c["points"].shape[0]
    assert k < train["X"].shape[0] <= 3 * k
    assert np.count_nonzero(train["y"] == 0) == k and np.count_nonzero(train["y"] > 0) == np.count_nonzero(train["y"] < 0)
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,f,noise\n0,0,-1,0.01\n1,0,0,0.01\n2,0,1,0.01\n")
    d = gpis.read_training_csv(str(csv))
    np.testing.assert_array_equal(d["X"], [[0, 0], [1, 0], [2, 0]])
    np.testing.assert_array_equal(d["noise"], [0.01] * 3)
    obj = tmp_path / "t.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    mesh = gpis.read_mesh(str(obj))
    assert mesh["vertices"].shape == (4, 3) and mesh["faces"].shape == (4, 3) and mesh["faces"].min() == 0


def test_help_documents_every_call_with_library_defaults():
    for f in (gpis.GaussianProcess, gpis.GaussianProcess.optimize, gpis.contact_distribution, gpis.evaluate_grasp,
              gpis.rank, gpis.ferrari_canny, gpis.render_tsdf, gpis.read_point_cloud):
        assert f.__doc__ and len(f.__doc__) > 80
    assert "method: str = '" in gpis.contact_distribution.__doc__
    assert "Back ends:" in gpis.GaussianProcess.__doc__


def test_contact_threads_do_not_change_the_result():
    X, y = toy_data(n=80, seed=8)
    gp = gpis.GaussianProcess(X, y, 1e-4, log_params=np.log([1.0, 0.7, 0.7]),
                              workspace={"lower": [-2.5, -2.5], "upper": [2.5, 2.5]})
    gp.fit()
    runs = [gpis.contact_distribution(gp, [-2.4, 0.1], [1, 0], T=30, method="conditional", threads=t,
                                      paper_formula=False, seed=4) for t in (1, 2)]
    np.testing.assert_array_equal(runs[0]["contact"]["probability"], runs[1]["contact"]["probability"])
    np.testing.assert_array_equal(runs[0]["normals"]["probability"], runs[1]["normals"]["probability"])
    assert runs[0]["contact"]["method"] == "conditional"


def test_example_grasp_from_cloud(tmp_path, capsys):
    import importlib.util
    import pathlib
    v = gpis.render_depth("marker", seed=1)
    cloud = tmp_path / "marker.xyz"
    gpis.write_point_cloud(str(cloud), v["true_hits"], v["surface_normals"])
    path = pathlib.Path(__file__).resolve().parents[2] / "examples" / "grasp_from_cloud.py"
    spec = importlib.util.spec_from_file_location("grasp_from_cloud", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    out = tmp_path / "ranking.json"
    assert example.main([str(cloud), "--candidates", "6", "--restarts", "1", "--out", str(out)]) == 0
    import json
    ranking = json.loads(out.read_text())
    assert len(ranking) == 6 and "#1 candidate" in capsys.readouterr().out
    assert sorted(r["index"] for r in ranking) == list(range(6))


def test_depth_views_and_the_ellipsoid_prior():
    """views fuses cameras around the object with an interior band; fit_object(views=N) sees a
    bundled object that way and gets the ellipsoid prior mean (auto), as `gpis grasp --views`."""
    one = gpis.render_depth("circle", seed=3)
    two = gpis.render_depth("circle", seed=3, views=2, interior_samples=1)
    assert two["surface_points"] > one["surface_points"]
    assert two["interior_points"] == two["surface_points"] and one["interior_points"] == 0
    assert np.all(two["y"][two["X"].shape[0] - two["interior_points"]:] < 0)
    gp = gpis.fit_object("circle", views=2, restarts=0)
    # The posterior far from the data returns to the ellipsoid: negative at the centre.
    assert gp.predict(np.array([[13.0, 13.0]]))[0][0] < 0
    with pytest.raises(gpis.UsageError, match="--views applies to bundled objects"):
        gpis.fit_object(data="nonexistent.csv", views=2)
    with pytest.raises(gpis.UsageError, match="--prior-mean: expected auto"):
        gpis.fit_object("circle", prior_mean="sphere")


def _twice_scanned_circle(tmp_path):
    """The unit circle's signed distance on a 13 x 13 grid over [-1.5, 1.5]^2, written twice (noise
    1e-4, then 4e-4) to a CSV: its points and the path."""
    g = np.linspace(-1.5, 1.5, 13)
    X = np.array([(x, y) for x in g for y in g])
    f = np.hypot(X[:, 0], X[:, 1]) - 1.0
    path = tmp_path / "twice.csv"
    rows = [f"{x},{y},{v},{nv}" for nv in (1e-4, 4e-4) for (x, y), v in zip(X, f)]
    path.write_text("x,y,f,noise\n" + "\n".join(rows) + "\n")
    return X, path


def test_fit_object_bins_coincident_observations(tmp_path):
    """bin= merges the observations per cell after the hyperparameters are fitted, as `--bin`:
    two scans of the same points give the posterior of one scan with the merged noise."""
    X, path = _twice_scanned_circle(tmp_path)
    merged = gpis.fit_object(data=str(path), bin=0.05, restarts=0)
    kept = gpis.fit_object(data=str(path), bin="off", restarts=0)
    assert kept.n == 2 * len(X) and merged.n == len(X)
    assert "--bin 0.05" in merged.binning and kept.binning == "none (--bin 0)"
    np.testing.assert_allclose(merged.noise, 1.0 / (1.0 / 1e-4 + 1.0 / 4e-4), rtol=1e-12)
    Q = np.array([[0.3, 0.9], [1.1, -0.2], [0.0, 0.0]])
    (m1, v1), (m2, v2) = merged.predict(Q), kept.predict(Q)
    np.testing.assert_allclose(m1, m2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v1, v2, rtol=0, atol=1e-9)
    with pytest.raises(gpis.UsageError, match="bin: 'coarse' is not"):
        gpis.fit_object(data=str(path), bin="coarse")
    with pytest.raises(gpis.UsageError, match="is not a cell side > 0"):
        gpis.fit_object(data=str(path), bin=-1.0)


def test_fit_object_row_budget(tmp_path):
    """row_budget= (as `--row-budget`): with bin='auto', more values than the budget are merged
    before the fit; 0 is no budget, a negative budget is a UsageError."""
    X, path = _twice_scanned_circle(tmp_path)
    budgeted = gpis.fit_object(data=str(path), row_budget=200, restarts=0)
    assert budgeted.binning.startswith(f"row budget: {2 * len(X)} values > 200")
    assert budgeted.n <= 200
    assert "row budget" not in gpis.fit_object(data=str(path), row_budget=0, restarts=0).binning
    with pytest.raises(gpis.UsageError, match="row_budget: -1 is not >= 0"):
        gpis.fit_object(data=str(path), row_budget=-1)


def test_fit_object_support_cap(tmp_path):
    """support_cap says how a compact kernel's support was capped: in 3-D the radius that holds
    min(2e7 / n, 2000) observations per row, whatever the workspace box; '' for a dense fit."""
    m = 1200
    z = 1.0 - (2.0 * np.arange(m) + 1.0) / m
    phi = 2.399963229728653 * np.arange(m)
    u = np.column_stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z])
    X = np.vstack([0.5 + 0.3 * u, 0.5 + 0.29 * u])
    f = np.concatenate([np.zeros(m), -0.01 * np.ones(m)])
    path = tmp_path / "sphere.csv"
    path.write_text("x,y,z,f,noise\n" + "\n".join(f"{a},{b},{c},{v},1e-6" for (a, b, c), v in zip(X, f)) + "\n")
    fitted = gpis.fit_object(data=str(path), restarts=0)
    assert fitted.solver == "sparse"
    assert fitted.support_cap.startswith("support capped at ")
    assert "observations per row = min(2e+07 / 2400, 2000)" in fitted.support_cap
    cap = float(fitted.support_cap.split()[3].rstrip(","))
    assert np.exp(fitted.log_params[-1]) <= cap * (1 + 1e-12)
    assert gpis.fit_object("circle", restarts=0).support_cap == ""


def test_prior_mean_error_names_the_argument():
    """A bad prior_mean is a UsageError naming the Python argument, not a CLI flag."""
    X = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(gpis.UsageError, match="^prior_mean: expected 'zero', 'max' or a finite number \\(got 'bogus'\\)"):
        gpis.GaussianProcess(X, np.zeros(3), 1e-4, prior_mean="bogus")


def test_prior_mean_reports_the_ellipsoid(tmp_path):
    """prior_mean is the constant for a constant prior and, for fit_object's ellipsoid (surface
    samples), its centre, radii and axes; prior_mean_reason says which and why, with the same
    centre and radii as the dict."""
    assert gpis.GaussianProcess(*toy_data()[:2], 1e-4, prior_mean=0.25).prior_mean == 0.25
    # The upper cap of a sphere (radius 0.3) seen from +z: surface points and free space above.
    m = 1500
    z = 1.0 - (2.0 * np.arange(m) + 1.0) / m
    phi = 2.399963229728653 * np.arange(m)
    u = np.column_stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z])[z > 0.5]
    X = np.vstack([0.5 + 0.3 * u, 0.5 + 0.3 * u + [0.0, 0.0, 0.03]])
    f = np.concatenate([np.zeros(len(u)), 0.02 * np.ones(len(u))])
    path = tmp_path / "cap.csv"
    path.write_text("x,y,z,f,noise\n" + "\n".join(f"{a},{b},{c},{v},1e-6" for (a, b, c), v in zip(X, f)) + "\n")
    fitted = gpis.fit_object(data=str(path), restarts=0)
    pm = fitted.prior_mean
    assert pm["kind"] == "ellipsoid"
    assert pm["center"].shape == (3,) and pm["radii"].shape == (3,) and pm["axes"].shape == (3, 3)
    np.testing.assert_allclose(pm["axes"].T @ pm["axes"], np.eye(3), atol=1e-12)
    reason = fitted.prior_mean_reason
    assert "ellipsoid of the" in reason and "placed by the" in reason
    centre = re.search(r"centre \(([^)]*)\), radii \(([^)]*)\)$", reason)
    assert centre, reason
    np.testing.assert_allclose([float(v) for v in centre.group(1).split()], pm["center"], rtol=1e-3, atol=1e-4)
    np.testing.assert_allclose([float(v) for v in centre.group(2).split()], pm["radii"], rtol=1e-3)
    assert gpis.fit_object("circle", restarts=0).prior_mean_reason.startswith("auto:")
