"""Bad input is a gpis exception naming the argument, with the library's one-line message."""
import numpy as np
import pytest

import gpis
from conftest import toy_data


def one_line(e):
    msg = str(e.value)
    assert msg and "\n" not in msg
    return msg


def test_hierarchy():
    for cls in (gpis.UsageError, gpis.InputError, gpis.NumericalError, gpis.IoError):
        assert issubclass(cls, gpis.Error) and issubclass(cls, Exception)


@pytest.mark.parametrize("X,expected", [
    (np.zeros(5), r"X: expected an array of shape \(n, d\).*got shape \(5,\)"),
    (np.zeros((5, 4)), r"X: .*got shape \(5, 4\)"),
    (np.zeros((2, 5, 2)), r"X: .*got shape \(2, 5, 2\)"),
    ("abc", r"X: expected a numeric array"),
])
def test_wrong_shapes_are_usage_errors(X, expected):
    with pytest.raises(gpis.UsageError, match=expected) as e:
        gpis.GaussianProcess(X, np.zeros(5), 0.01)
    one_line(e)


def test_no_silent_broadcast():
    X, y = toy_data(n=10)
    with pytest.raises(gpis.UsageError, match=r"y: expected an array of shape \(10,\), got shape \(10, 1\)"):
        gpis.GaussianProcess(X, y[:, None], 0.01)
    with pytest.raises(gpis.UsageError, match=r"noise: expected an array of shape \(10,\)"):
        gpis.GaussianProcess(X, y, np.full(9, 0.01))


@pytest.mark.parametrize("where", ["X", "y", "noise"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_values_are_input_errors(where, bad):
    X, y = toy_data(n=10)
    noise = np.full(10, 0.01)
    {"X": X, "y": y, "noise": noise}[where].flat[3] = bad
    with pytest.raises(gpis.InputError, match=where + r": .*(not finite)") as e:
        gpis.GaussianProcess(X, y, noise)
    one_line(e)


@pytest.mark.parametrize("noise", [0.0, -1.0])
def test_non_positive_noise_is_an_input_error(noise):
    X, y = toy_data(n=10)
    with pytest.raises(gpis.InputError, match=r"noise: entry 0 is .*expected a variance > 0"):
        gpis.GaussianProcess(X, y, noise)


def test_query_of_the_wrong_dimension(toy_gp):
    with pytest.raises(gpis.UsageError, match=r"Q: expected an array of shape \(n, 2\), got shape \(4, 3\)"):
        toy_gp.predict(np.zeros((4, 3)))
    with pytest.raises(gpis.InputError, match=r"Q: row 1 is not finite"):
        toy_gp.predict(np.array([[0.0, 0.0], [np.nan, 0.0]]))


def test_usage_errors_of_options(toy_gp):
    X, y = toy_data(n=10)
    with pytest.raises(gpis.UsageError, match="kernel"):
        gpis.GaussianProcess(X, y, 0.01, kernel="nope")
    with pytest.raises(gpis.UsageError, match="solver: unknown solver 'nope'"):
        gpis.GaussianProcess(X, y, 0.01, solver="nope")
    with pytest.raises(gpis.UsageError, match="solver_options: unknown setting 'nope'"):
        gpis.GaussianProcess(X, y, 0.01, solver_options={"nope": 1})
    with pytest.raises(gpis.UsageError, match="log_params"):
        toy_gp.log_params = [0.0]
    with pytest.raises(gpis.UsageError, match="method: unknown method 'x'"):
        gpis.contact_distribution(toy_gp, [-2, 0], [1, 0], method="x")
    with pytest.raises(gpis.UsageError, match="restarts"):
        toy_gp.optimize(restarts=-1)


def test_input_errors_of_files(tmp_path):
    with pytest.raises(gpis.InputError) as e:
        gpis.read_training_csv(str(tmp_path / "missing.csv"))
    assert "missing.csv" in one_line(e)
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,f,noise\n0,0,zz,0.1\n")
    with pytest.raises(gpis.InputError, match=r"bad.csv:2"):
        gpis.read_training_csv(str(bad))
    with pytest.raises(gpis.InputError, match="grasp"):
        toy = gpis.GaussianProcess(*toy_data(n=10), 0.01)
        toy.fit()
        gpis.evaluate_grasp(toy, {"friction": 0.5, "contacts": []}, samples=0)


def test_numerical_error():
    # Two coincident points with almost no noise: not positive definite, and no jitter allowed.
    X = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    gp = gpis.GaussianProcess(X, np.array([0.0, 0.1, 1.0]), 1e-300, solver_options={"jitter_max": 0.0})
    with pytest.raises(gpis.NumericalError) as e:
        gp.fit()
    one_line(e)
    assert not gp.fitted


def test_io_error(toy_gp, tmp_path):
    with pytest.raises(gpis.IoError) as e:
        toy_gp.save(str(tmp_path / "no" / "such" / "dir" / "m.json"))
    one_line(e)
