"""Tests for logged datasets: IO, validation, imputation, simulation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import imputation, logged
from mjx_bite.logged import LoggedData


def _tiny(num_rows: int = 4, d: int = 2) -> LoggedData:
    rng = np.random.default_rng(0)
    return LoggedData(
        food=np.array(["carrot", "banana, ripe", "carrot", "melon"] * 2)[:num_rows],
        action=np.array([0, 5, 3, 2, 1, 4, 0, 0], np.int32)[:num_rows],
        loss=np.array([1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0], np.float32)[:num_rows],
        propensity=np.array([1 / 6, 0.5, 0.25, 1.0, 0.1, 0.2, 0.3, 0.4], np.float32)[
            :num_rows
        ],
        x=rng.normal(size=(num_rows, d)).astype(np.float32),
    )


def _assert_same(a: LoggedData, b: LoggedData) -> None:
    for name in LoggedData._fields:
        va, vb = getattr(a, name), getattr(b, name)
        assert va.dtype == vb.dtype, name
        np.testing.assert_array_equal(va, vb, err_msg=name)


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
@pytest.mark.parametrize("d", [0, 3])
def test_round_trip(tmp_path, suffix, d):
    data = logged.check_logged(_tiny(4, d))
    path = tmp_path / f"log{suffix}"
    logged.save_logged(path, data)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temp files left
    back = logged.load_logged(path)
    assert back.food.dtype.kind == "U" and back.action.dtype == np.int32
    assert back.loss.dtype == back.propensity.dtype == back.x.dtype == np.float32
    assert back.x.shape == (4, d)
    _assert_same(back, data)


def test_csv_column_order_and_header(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text(
        "x1,propensity,food,x0,loss,action\n0.5,0.25,apple,1.5,1,3\n-1,1,pear,2,0,0\n"
    )
    data = logged.load_logged(path)
    np.testing.assert_array_equal(data.x, [[1.5, 0.5], [2.0, -1.0]])
    np.testing.assert_array_equal(data.action, [3, 0])
    np.testing.assert_array_equal(data.food, ["apple", "pear"])
    logged.save_logged(path, data)
    assert path.read_text().splitlines()[0] == "food,action,loss,propensity,x0,x1"


_HEADER = "food,action,loss,propensity,x0,x1"
_GOOD = "apple,1,0,0.5,0.1,0.2"


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "empty"),
        (_HEADER + "\n", "no rows"),
        ("food,action,loss,x0\napple,1,0,0.1\n", "missing column 'propensity'"),
        ("food,action,loss,propensity,x0,x2\napple,1,0,0.5,1,2\n", r"missing \['x1'\]"),
        ("food,action,loss,propensity,xa\napple,1,0,0.5,1\n", "'xa'"),
        ("food,action,loss,propensity,y\napple,1,0,0.5,1\n", "unexpected columns"),
        (
            f"{_HEADER}\n{_GOOD}\napple,one,0,0.5,0.1,0.2\n",
            "'action' is not numeric at row 1",
        ),
        (f"{_HEADER}\n{_GOOD}\napple,1,0,0.5,0.1,\n", "'x1' is not numeric at row 1"),
        (f"{_HEADER}\napple,1,0,0.5,abc,0\n", "'x0' is not numeric at row 0"),
        (f"{_HEADER}\n{_GOOD}\n{_GOOD}\napple,6,0,0.5,0,0\n", r"outside 0..5 at row 2"),
        (f"{_HEADER}\napple,-1,0,0.5,0,0\n", "outside 0..5 at row 0"),
        (f"{_HEADER}\napple,1.5,0,0.5,0,0\n", "'action' is not an integer"),
        (
            f"{_HEADER}\n{_GOOD}\napple,1,0,0,0,0\n",
            r"'propensity' is not in \(0, 1\] at row 1",
        ),
        (f"{_HEADER}\napple,1,0,1.2,0,0\n", "'propensity' is not in"),
        (f"{_HEADER}\n{_GOOD}\napple,1,nan,0.5,0,0\n", "'loss' is NaN or inf at row 1"),
        (f"{_HEADER}\napple,1,0,0.5,0,inf\n", "'x1' is NaN or inf at row 0"),
        (f"{_HEADER}\n,1,0,0.5,0,0\n", "'food' is empty at row 0"),
        ("food,action,loss,propensity,x0,x0\napple,1,0,0.5,1,2\n", "duplicated"),
    ],
)
def test_csv_validation(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        logged.load_logged(path)


def _npz(tmp_path, **arrays):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    return path


def test_npz_validation(tmp_path):
    good = logged.check_logged(_tiny())._asdict()
    cases = [
        ({k: v for k, v in good.items() if k != "loss"}, "missing array 'loss'"),
        ({**good, "loss": good["loss"][:3]}, r"'loss' has shape \(3,\)"),
        ({**good, "x": good["x"][:3]}, r"x has shape \(3, 2\)"),
        ({**good, "action": np.array([0, 1, 9, 2])}, "outside 0..5 at row 2"),
        (
            {**good, "propensity": np.array([0.5, -0.1, 0.5, 2.0])},
            r"row 1 \(and 1 more\)",
        ),
        (
            {**good, "loss": np.array([0, np.inf, 0, 0])},
            "'loss' is NaN or inf at row 1",
        ),
        ({**good, "food": np.array([1, 2, 3, 4])}, "food must be strings"),
        ({**good, "x": np.full((4, 2), 1e39)}, "'x0' is NaN or inf at row 0"),
        ({**good, "propensity": np.array([0.5, 1e-50, 0.5, 0.5])}, "at row 1"),
        ({**good, "food": good["food"][:0], "action": good["action"][:0]}, "no rows"),
        ({**good, "action": good["action"].astype(object)}, "without pickle"),
    ]
    for arrays, match in cases:
        with pytest.raises(ValueError, match=match):
            logged.load_logged(_npz(tmp_path, **arrays))


def test_path_errors(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        logged.load_logged(tmp_path / "missing.csv")
    (tmp_path / "log.txt").write_text("x")
    with pytest.raises(ValueError, match=".csv or .npz"):
        logged.load_logged(tmp_path / "log.txt")
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(ValueError, match="empty"):
        logged.load_logged(tmp_path / "empty.npz")
    with pytest.raises(ValueError, match=".csv or .npz"):
        logged.save_logged(tmp_path / "log.json", _tiny())
    with pytest.raises(ValueError, match="outside 0..1"):
        logged.check_logged(_tiny(), num_arms=2)


def _hand_data() -> LoggedData:
    # Uniform logging over K = 3: p = 1/3. Food "a": action 0 -> losses 1, 0;
    # action 1 -> 1; action 2 never logged. Food "b": action 2 -> 0 only.
    return LoggedData(
        food=np.array(["a", "a", "a", "b"]),
        action=np.array([0, 0, 1, 2], np.int32),
        loss=np.array([1, 0, 1, 0], np.float32),
        propensity=np.full(4, 1 / 3, np.float32),
        x=np.zeros((4, 1), np.float32),
    )


def test_impute_dm_hand_computed():
    dm = imputation.impute_dm(_hand_data(), num_arms=3)
    assert dm.dtype == np.float64
    # l_hat(a) = [1/2, 1, fallback = food mean 2/3]; l_hat(b) = [0, 0, 0] (fallback
    # to b's mean loss 0 for actions 0 and 1).
    row_a = [0.5, 1.0, 2 / 3]
    np.testing.assert_allclose(dm, [row_a, row_a, row_a, [0, 0, 0]], atol=1e-12)


def test_impute_dr_hand_computed():
    dr = imputation.impute_dr(_hand_data(), num_arms=3)
    p = np.float64(np.float32(1 / 3))  # stored propensity, float32 then widened
    # Row 0: a_obs = 0, l = 1: l_DR[0] = 0.5 + (1 - 0.5) / p (= 0.5 + 3 * 0.5 = 2).
    # Row 1: a_obs = 0, l = 0: 0.5 + (0 - 0.5) / p = -1. Row 2: a_obs = 1, l = 1:
    # 1 + 0 / p. Row 3: b, a_obs = 2, l = 0: 0 + 0.
    expected = [
        [0.5 + 0.5 / p, 1.0, 2 / 3],
        [0.5 - 0.5 / p, 1.0, 2 / 3],
        [0.5, 1.0, 2 / 3],
        [0.0, 0.0, 0.0],
    ]
    np.testing.assert_allclose(dr, expected, atol=1e-12)
    # The published form K * (...) under uniform logging, to float32 precision of p.
    np.testing.assert_allclose(dr[:2, 0], [2.0, -1.0], atol=1e-6)


def test_impute_dr_nonuniform_propensity():
    data = _hand_data()._replace(propensity=np.array([0.5, 0.25, 1.0, 0.8], np.float32))
    dr = imputation.impute_dr(data, num_arms=3)
    np.testing.assert_allclose(dr[:, 0], [0.5 + 0.5 / 0.5, 0.5 - 0.5 / 0.25, 0.5, 0.0])


def test_impute_arrays_matches_numpy():
    data = logged.check_logged(_tiny(8))
    names, food_id = np.unique(data.food, return_inverse=True)
    dm, dr = jax.jit(imputation.impute_arrays, static_argnums=(4, 5))(
        jnp.asarray(food_id, jnp.int32),
        jnp.asarray(data.action),
        jnp.asarray(data.loss),
        jnp.asarray(data.propensity),
        names.size,
        6,
    )
    np.testing.assert_allclose(dm, imputation.impute_dm(data), atol=1e-6)
    np.testing.assert_allclose(dr, imputation.impute_dr(data), atol=1e-5)


def test_generate_logged():
    n, k = 4000, 6
    mean_loss = np.tile(np.linspace(0.05, 0.95, k, dtype=np.float32), (n, 1))
    foods = np.array(["a", "b"] * (n // 2))
    data = logged.generate_logged(jax.random.key(0), mean_loss, np.ones((n, 2)), foods)
    assert data.action.dtype == np.int32 and data.loss.dtype == np.float32
    np.testing.assert_allclose(data.propensity, 1 / 6)
    assert set(np.unique(data.loss)) <= {0.0, 1.0}
    counts = np.bincount(data.action, minlength=k)
    assert counts.min() > n / k - 4 * np.sqrt(n / k)
    rates = np.bincount(data.action, weights=data.loss, minlength=k) / counts
    np.testing.assert_allclose(rates, mean_loss[0], atol=0.08)
    again = logged.generate_logged(jax.random.key(0), mean_loss, np.ones((n, 2)), foods)
    _assert_same(data, again)


def test_generate_logged_nonuniform_and_errors():
    n, k = 200, 3
    probs = np.tile([0.7, 0.3, 0.0], (n, 1))
    data = logged.generate_logged(
        jax.random.key(1),
        np.zeros((n, k)),
        np.zeros((n, 1)),
        np.array(["a"] * n),
        probs,
    )
    assert (data.action != 2).all()
    np.testing.assert_allclose(data.propensity, probs[np.arange(n), data.action])
    with pytest.raises(ValueError, match="mean_loss must lie in"):
        logged.generate_logged(
            jax.random.key(0),
            np.full((2, 3), 2.0),
            np.zeros((2, 1)),
            np.array(["a", "b"]),
        )
    with pytest.raises(ValueError, match="sum to 1"):
        logged.generate_logged(
            jax.random.key(0),
            np.zeros((2, 3)),
            np.zeros((2, 1)),
            np.array(["a", "b"]),
            np.full((2, 3), 0.5),
        )
    with pytest.raises(ValueError, match="must have n=2 rows"):
        logged.generate_logged(
            jax.random.key(0), np.zeros((2, 3)), np.zeros((3, 1)), np.array(["a", "b"])
        )
