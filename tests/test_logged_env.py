"""LoggedEnv: DR/DM replay of a hand-made logged dataset, as the published simulator."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from ml_collections import ConfigDict

from mjx_bite import bandits
from mjx_bite.envs.logged import LoggedSpec, logged_params, make, make_logged_env
from mjx_bite.logged import LoggedData, save_logged
from mjx_bite.run import make_run, split_run_key
from mjx_bite.sweep import build_grid, run_grid
from tests.forms import assert_forms_agree

# Two foods, uniform logging over K = 6 (p = 1/6).
FOOD = np.array(["apple", "apple", "apple", "apple", "carrot", "carrot"])
ACTION = np.array([0, 0, 4, 2, 1, 5], np.int32)
LOSS = np.array([1, 0, 0, 1, 1, 0], np.float32)
X = np.arange(12, dtype=np.float32).reshape(6, 2) / 10.0

# By hand: l_hat(apple) = [a0: (1+0)/2, a1: food mean 2/4, a2: 1, a3: .5, a4: 0,
# a5: .5]; l_hat(carrot) = [.5, a1: 1, .5, .5, .5, a5: 0]. DR adds
# 6 * (l_obs - l_hat(food, a_obs)) at the logged action: +3 on row 0, -3 on row 1,
# 0 on the others.
APPLE = [0.5, 0.5, 1.0, 0.5, 0.0, 0.5]
CARROT = [0.5, 1.0, 0.5, 0.5, 0.5, 0.0]
DM = np.array([APPLE] * 4 + [CARROT] * 2)
DR = DM.copy()
DR[0, 0], DR[1, 0] = 3.5, -2.5


def data():
    p = np.full(6, 1 / 6, np.float32)
    return LoggedData(food=FOOD, action=ACTION, loss=LOSS, propensity=p, x=X)


@pytest.mark.parametrize("imputation,expected", [("dr", DR), ("dm", DM)])
def test_imputed_vectors_by_hand(imputation, expected):
    params = logged_params(data(), imputation)
    np.testing.assert_allclose(params.imputed, expected, atol=1e-6)
    np.testing.assert_allclose(params.features, X)


def test_dr_env_reproduces_the_published_simulator_in_make_run():
    """Losses the env returns for the chosen actions are the hand-made DR entries."""
    params = logged_params(data(), "dr")
    env = make_logged_env(2, horizon=6)
    bandit = bandits.make("egreedy", 6, 2)
    run = jax.jit(make_run(bandit, env, 6, checkpoints=(6,), record=True))
    for seed in range(3):
        key = jax.random.key(seed)
        m = run(params, bandits.Hyper(reg=1.0, epsilon=1.0), key, None)
        perm = np.asarray(env.reset(split_run_key(key)[0], params))
        rows, actions = perm[:6], np.asarray(m.actions)
        np.testing.assert_allclose(m.losses, DR[rows, actions], atol=1e-6)
        regret = DR[rows, actions] - DR[rows].min(1)
        np.testing.assert_allclose(m.regret, [regret.sum()], rtol=1e-5, atol=1e-5)


def test_rows_are_drawn_without_replacement():
    params = logged_params(data(), "dr")
    env = make_logged_env(2)
    keys = jax.random.split(jax.random.key(0), 20)
    perms = np.asarray(jax.vmap(lambda k: env.reset(k, params))(keys))
    for perm in perms:
        np.testing.assert_array_equal(np.sort(perm), np.arange(6))
    assert len({tuple(p) for p in perms}) > 1  # seeds see different orders
    shown = [
        int(env.observe(None, params, perms[0], jnp.int32(t)).info) for t in range(6)
    ]
    np.testing.assert_array_equal(shown, perms[0])


def test_horizon_longer_than_data_is_an_error_before_compile():
    params = logged_params(data(), "dr")
    env = make_logged_env(2, horizon=7)
    run = make_run(bandits.make("linucb", 6, 2), env, 7, checkpoints=(7,))
    with pytest.raises(ValueError, match="exceeds the 6 logged rows"):
        jax.jit(run)(params, bandits.Hyper(), jax.random.key(0), None)


def test_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match="imputation"):
        logged_params(data(), "ips")
    good = tmp_path / "logged.csv"
    save_logged(good, data())
    cfg = LoggedSpec(path=str(good), imputation="dr")
    env, params, prior = make(cfg, 2)
    assert prior is None and env.dim == 2
    np.testing.assert_allclose(params.imputed, DR, atol=1e-6)
    with pytest.raises(ValueError, match="exceeds the 6 logged rows"):
        make(cfg, 2, horizon=10)
    with pytest.raises(ValueError, match="d=2"):
        make(cfg, 3)
    bad = tmp_path / "bad.csv"
    text = good.read_text().splitlines()
    cells = text[3].split(",")
    cells[1] = "7"  # action outside 0..5
    bad.write_text("\n".join([*text[:3], ",".join(cells), *text[4:]]) + "\n")
    with pytest.raises(ValueError, match="bad.csv.*'action' is outside 0..5 at row 2"):
        make(LoggedSpec(path=str(bad)), 2)


def test_runs_in_run_grid():
    params = logged_params(data(), "dr")
    env = make_logged_env(2, horizon=5)
    bandit = bandits.make("linucb", 6, 2)
    grid = build_grid("linucb", {"alpha": (0.0, 1.0)}, 3, bandits.Hyper(reg=1.0))
    m = run_grid(
        bandit, env, params, grid, 5, checkpoints=(1, 5), chunk_size=4, progress=False
    )
    assert m.regret.shape == (6, 2)
    assert np.isfinite(m.regret).all() and (m.regret[:, 1] >= -1e-6).all()
    np.testing.assert_array_equal(m.action_counts.sum(1), 5)


def test_pooled_replay_equals_dense():
    """The logged rows are the context pool: a pooled grid replays like the dense."""
    params = logged_params(data(), "dr")
    env = make_logged_env(2, horizon=6)
    np.testing.assert_array_equal(env.context_pool(params), X)
    grid = build_grid("egreedy", {"epsilon": (0.0, 0.5)}, 4, bandits.Hyper(reg=1.0))
    bandit = bandits.make_for_runner("egreedy", 6, 2)
    assert_forms_agree(bandit, env, params, grid, 6, atol=1e-5)


def test_a_sweep_over_logged_data_without_a_path_names_the_field(capsys):
    from mjx_bite import cli

    argv = ["mjx-bite", "sweep", "--config=sweeps/smoke.py"]
    argv += ["--config.base.env.name=logged", "--out", "unused"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "env.path" in err and "needs a data file" in err


def test_logged_fields_are_checked_against_the_data(tmp_path):
    from mjx_bite import specs

    good = tmp_path / "logged.csv"
    save_logged(good, data())
    base = dict(name="logged", path=str(good))
    specs.env_spec(ConfigDict(base), (2,), 6, 6)  # fits
    with pytest.raises(ValueError, match="no such file"):
        specs.env_spec(ConfigDict(dict(base, path=str(tmp_path / "x.csv"))), (2,), 6, 6)
    with pytest.raises(ValueError, match="not dim=3"):
        specs.env_spec(ConfigDict(base), (2, 3), 6, 6)
    with pytest.raises(ValueError, match="exceeds the 6 logged rows"):
        specs.env_spec(ConfigDict(base), (2,), 6, 7)
    with pytest.raises(ValueError, match="imputation"):
        specs.env_spec(ConfigDict(dict(base, imputation="ips")), (2,), 6, 6)
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['pth'\]"):
        specs.env_spec(ConfigDict(dict(name="logged", pth="x")), (2,), 6, 6)
