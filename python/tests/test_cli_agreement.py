"""Every call's result equals the C++ CLI's JSON for the same inputs and seed (build/apps/gpis,
$GPIS_EXE): the module and the tool run the same library code, so the numbers are identical."""
import json
import subprocess

import numpy as np
import pytest

import gpis
from conftest import plain


def run(cli, *args):
    out = subprocess.run([cli, *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


def cli_ranking(cli, tmp_path, *args):
    """`gpis rank --object marker ARGS --out FILE`'s JSON report."""
    out = str(tmp_path / "r.json")
    run(cli, "rank", "--object", "marker", *args, "--out", out)
    with open(out) as f:
        return json.load(f)


def test_grasp_report_equals_gpis_grasp(cli):
    ref = json.loads(run(cli, "grasp", "--object", "marker", "--samples", "100", "--seed", "2", "--json"))
    gp = gpis.fit_object("marker", seed=2)
    report = gpis.evaluate_grasp(gp, gpis.default_grasp(gp, 0.5), samples=100, seed=2)
    assert isinstance(report["lines"][0]["probability"], np.ndarray)
    assert plain(gpis.without_timings(report)) == gpis.without_timings(ref)


def test_fit_and_predict_equal_gpis_fit_and_predict(cli, tmp_path):
    data, model, query, pred = (str(tmp_path / f) for f in ("d.csv", "m.json", "q.csv", "p.json"))
    run(cli, "render", "--object", "tape", "--resolution", "20", "--seed", "4", "--out", data)
    fit = json.loads(run(cli, "fit", "--data", data, "--optimize", "--restarts", "2", "--seed", "5", "--out", model,
                         "--json"))
    d = gpis.read_training_csv(data)
    gp = gpis.GaussianProcess(d["X"], d["y"], d["noise"])
    gp.optimize(restarts=2, seed=5)
    assert gp.param_names == fit["param_names"]
    assert gp.log_params.tolist() == fit["log_params"]
    assert gp.log_marginal_likelihood() == fit["lml"]
    Q = np.random.default_rng(0).uniform(1, 25, (20, 2))
    with open(query, "w") as f:
        f.write("x,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in Q))
    run(cli, "predict", "--model", model, "--query", query, "--gradient", "--out", pred)
    with open(pred) as f:
        ref = json.load(f)
    mean, var, g, gc = gp.predict(Q, gradient=True)
    assert mean.tolist() == ref["mean"] and var.tolist() == ref["variance"]
    assert g.tolist() == ref["gradient"] and gc.tolist() == ref["gradient_cov"]
    loaded = gpis.load_model(model)
    assert loaded.predict(Q, gradient=True)[0].tolist() == ref["mean"]


def test_contact_distribution_equals_gpis_contact(cli, tmp_path):
    out = str(tmp_path / "c.json")
    method = gpis.contact_distribution.__doc__.split("method: str = '")[1].split("'")[0]  # the library's default
    run(cli, "contact", "--object", "marker", "--start", "1,12.7", "--direction", "1,0", "--points", "40",
        "--no-paper", "--samples", "1000", "--seed", "3", "--method", method, "--out", out)
    with open(out) as f:
        ref = json.load(f)
    r = gpis.render_tsdf("marker", occlude=True, seed=3)
    gp = gpis.GaussianProcess(r["X"], r["y"], r["noise"], log_params=np.log([1.0, 2.0, 2.0]) + np.log(r["spacing"]))
    gp.fit()
    assert gp.log_params.tolist() == ref["hyperparameters"]["log_values"]
    d = gpis.contact_distribution(gp, [1, 12.7], [1, 0], {"lower": [1, 1], "upper": [25, 25]}, T=40, seed=3,
                                  paper_formula=False)  # the library's defaults, as gpis contact's
    c = ref["contact"]
    assert d["contact"]["method"] == c["method"]
    assert d["line"]["t"].tolist() == ref["line"]["t"]
    assert d["contact"]["probability"].tolist() == c["exact_3b"]
    assert d["contact"]["std_error"].tolist() == c["exact_3b_std_error"]
    assert d["contact"]["p_miss"] == c["p_miss"]
    assert d["contact_parameters"]["mean"].tolist() == ref["grasp_parameters"]["c_bar"]
    assert d["normals"]["probability"].tolist() == ref["normals"]["analytic"]
    assert d["normal_parameters"]["mean_direction"].tolist() == ref["grasp_parameters"]["n_bar"]


def test_rank_equals_gpis_rank(cli, tmp_path):
    ref = cli_ranking(cli, tmp_path, "--candidates", "6", "--points", "20", "--seed", "1", "--threads", "2")
    gp = gpis.fit_object("marker", seed=1)
    ranked = gpis.rank(gp, 6, by=ref["criterion"], points=20, seed=1, threads=1)
    assert plain(ranked) == ref["ranking"]


def test_rank_defaults_equal_gpis_rank_defaults(cli, tmp_path):
    # points=None is `gpis rank`'s default too: 25 even points per 2-D line.
    ref = cli_ranking(cli, tmp_path, "--candidates", "4", "--seed", "1", "--threads", "1")
    gp = gpis.fit_object("marker", seed=1)
    assert ref["criterion"] == "ql"  # --by auto in 2-D
    ranked = gpis.rank(gp, 4, seed=1, threads=1)
    assert plain(ranked) == ref["ranking"]
    assert plain(gpis.rank(gp, 4, by="auto", seed=1, threads=1)) == ref["ranking"]
    with pytest.raises(gpis.UsageError, match=r"--by: 'best' is not one of ql .*, or auto \(ql in 2-D, pfc in 3-D\)"):
        gpis.rank(gp, 4, by="best")


def test_rank_with_a_screen_equals_gpis_rank(cli, tmp_path):
    # By P(force closure), the best 3 of 6 by the screen evaluated fully, the rest screened out.
    ref = cli_ranking(cli, tmp_path, "--candidates", "6", "--by", "pfc", "--screen", "3", "--samples", "50",
                      "--seed", "2", "--threads", "2")
    assert ref["screen"]["fully_evaluated"] == 3
    assert [r["screened_out"] for r in ref["ranking"]] == [False] * 3 + [True] * 3
    gp = gpis.fit_object("marker", seed=2)
    ranked = gpis.rank(gp, 6, by="pfc", screen=3, samples=50, seed=2, threads=1)
    assert plain(ranked) == ref["ranking"]


def test_rank_by_ql_with_a_screen_equals_gpis_rank(cli, tmp_path):
    # By Q_l, the best 4 of 12 at the screen's budget evaluated again at the ranking's: their
    # scores are those of the unscreened ranking; the rest follow with their screen_score.
    ref = cli_ranking(cli, tmp_path, "--candidates", "12", "--by", "ql", "--screen", "4", "--seed", "2",
                      "--threads", "2")
    assert ref["screen"]["fully_evaluated"] == 4
    assert [r["screened_out"] for r in ref["ranking"]] == [False] * 4 + [True] * 8
    gp = gpis.fit_object("marker", seed=2)
    ranked = gpis.rank(gp, 12, by="ql", screen=4, seed=2, threads=1)
    assert plain(ranked) == ref["ranking"]
    unscreened = {r["index"]: r["score"] for r in gpis.rank(gp, 12, by="ql", screen=0, seed=2, threads=1)}
    assert all(r["score"] == unscreened[r["index"]] for r in ranked[:4])
    assert all(r["score"] == r["screen_score"] and not r["valid"] for r in ranked[4:])


def test_objects_equal_gpis_objects(cli):
    assert plain(gpis.objects()) == json.loads(run(cli, "objects", "--json"))


def test_render_and_csv_reader_equal_gpis_render(cli, tmp_path):
    out = str(tmp_path / "r.csv")
    run(cli, "render", "--object", "loofa", "--resolution", "18", "--seed", "7", "--view", "13,-23", "--out", out)
    r = gpis.render_tsdf("loofa", resolution=18, seed=7, view_position=[13, -23])
    d = gpis.read_training_csv(out)
    # the CSV has 17 significant digits: the same doubles
    np.testing.assert_array_equal(d["X"], r["X"])
    np.testing.assert_array_equal(d["y"], r["y"])
    np.testing.assert_array_equal(d["noise"], r["noise"])


def test_rank_with_eq13_normals_equals_gpis_rank(cli, tmp_path):
    # normals="eq13" is `gpis rank --normals eq13`; it changes the scores (the default is the first
    # crossing), and a bad value is the same error as the flag's, naming the keyword.
    ref = cli_ranking(cli, tmp_path, "--candidates", "4", "--seed", "1", "--threads", "1", "--normals", "eq13")
    gp = gpis.fit_object("marker", seed=1)
    ranked = gpis.rank(gp, 4, seed=1, threads=1, normals="eq13")
    assert plain(ranked) == ref["ranking"]
    default = gpis.rank(gp, 4, seed=1, threads=1)
    assert [r["score"] for r in plain(default)] != [r["score"] for r in plain(ranked)]
    with pytest.raises(gpis.UsageError, match="normals: 'exact' is not one of first-crossing"):
        gpis.rank(gp, 4, normals="exact")


def test_rank_max_miss_equals_gpis_rank(cli, tmp_path):
    # max_miss is `gpis rank --max-miss`: by Q_l the entries carry p_miss_union_bound and may_miss
    # (the bound above max_miss), and the ranking's JSON its max_miss; a bad value is the flag's error.
    ref = cli_ranking(cli, tmp_path, "--candidates", "8", "--by", "ql", "--max-miss", "0.5", "--seed", "3",
                      "--threads", "1")
    assert ref["max_miss"] == 0.5
    gp = gpis.fit_object("marker", seed=3)
    ranked = gpis.rank(gp, 8, by="ql", max_miss=0.5, seed=3, threads=1)
    assert plain(ranked) == ref["ranking"]
    for r in ranked:
        assert r["p_miss_union_bound"] >= r["p_miss_max"]
        assert r["may_miss"] == (r["p_miss_union_bound"] > 0.5)
    assert all("may_miss" not in r for r in gpis.rank(gp, 2, by="pfc", samples=10, seed=3, threads=1))
    with pytest.raises(gpis.UsageError, match=r"ranking: --max-miss must be in \[0, 1\]"):
        gpis.rank(gp, 4, max_miss=1.5)


def test_evaluate_grasp_threads_equals_gpis_grasp_threads(cli):
    # threads=N is `gpis grasp --threads N`; the evaluation does not depend on it (the Monte Carlo's
    # moments by OpenBLAS's round-off only, pipeline/grasp_job.h); a bad value is the flag's error.
    ref = json.loads(run(cli, "grasp", "--object", "marker", "--samples", "50", "--seed", "4", "--threads", "1", "--json"))
    gp = gpis.fit_object("marker", seed=4)
    grasp = gpis.default_grasp(gp, 0.5)
    one = plain(gpis.without_timings(gpis.evaluate_grasp(gp, grasp, samples=50, seed=4, threads=1)))
    assert one == gpis.without_timings(ref)
    two = plain(gpis.without_timings(gpis.evaluate_grasp(gp, grasp, samples=50, seed=4, threads=2)))
    mc_one, mc_two = one.pop("monte_carlo"), two.pop("monte_carlo")
    assert two == one
    assert mc_two["p_force_closure"] == mc_one["p_force_closure"]
    assert mc_two["mean"] == pytest.approx(mc_one["mean"], rel=1e-8)
    with pytest.raises(gpis.UsageError, match=r"--threads must be >= 0"):
        gpis.evaluate_grasp(gp, grasp, threads=-1)


def test_rank_on_shared_shapes_equals_gpis_rank(cli, tmp_path):
    # shared=N is `gpis rank --shared N`: by P(force closure) on a compact kernel the best N fully
    # evaluated are counted again on shapes they share, ranked first, their own count kept; a bad
    # value is the flag's error.
    ref = cli_ranking(cli, tmp_path, "--candidates", "6", "--by", "pfc", "--screen", "4", "--samples", "40",
                      "--shared", "3", "--shared-samples", "100", "--kernel", "wendland4", "--solver", "sparse",
                      "--seed", "2", "--threads", "2")
    assert ref["shared_shapes"]["shared_by"] == 3
    assert [r["shared_shapes"] for r in ref["ranking"]] == [True] * 3 + [False] * 3
    gp = gpis.fit_object("marker", seed=2, kernel="wendland4", solver="sparse")
    ranked = gpis.rank(gp, 6, by="pfc", screen=4, samples=40, shared=3, shared_samples=100, seed=2, threads=1)
    assert plain(ranked) == ref["ranking"]
    assert all("own_p_force_closure" in r for r in ranked[:3])
    with pytest.raises(gpis.UsageError, match="ranking: --shared must be >= 0"):
        gpis.rank(gp, 4, by="pfc", shared=-1)
