"""Tests for the off-policy estimators and the bias/variance study."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import imputation, logged, ope


def _problem(n: int = 50, k: int = 4, seed: int = 0):
    rng = np.random.default_rng(seed)
    logging = rng.dirichlet(np.ones(k), size=n)
    actions = np.array([rng.choice(k, p=p) for p in logging])
    propensities = logging[np.arange(n), actions]
    target = rng.dirichlet(np.ones(k) * 0.5, size=n)
    losses = rng.binomial(1, 0.4, size=n).astype(np.float64)
    loss_hat = rng.uniform(size=(n, k))
    return dict(
        actions=actions,
        losses=losses,
        propensities=propensities,
        target_probs=target,
        loss_hat=loss_hat,
    )


def test_hand_computed():
    # Two rounds, K = 2. Round 0: a=0, l=1, p=0.5, pi=(0.25, 0.75), q=(0.5, 0.2).
    # Round 1: a=1, l=0, p=0.25, pi=(1, 0), q=(0.4, 0.6).
    inputs = dict(
        actions=np.array([0, 1]),
        losses=np.array([1.0, 0.0]),
        propensities=np.array([0.5, 0.25]),
        target_probs=np.array([[0.25, 0.75], [1.0, 0.0]]),
        loss_hat=np.array([[0.5, 0.2], [0.4, 0.6]]),
    )
    dm0, dm1 = 0.25 * 0.5 + 0.75 * 0.2, 0.4
    ips0, ips1 = 0.25 / 0.5 * 1.0, 0.0
    dr0, dr1 = dm0 + 0.25 / 0.5 * (1.0 - 0.5), dm1 + 0.0
    assert ope.estimate("dm", **inputs) == pytest.approx((dm0 + dm1) / 2, abs=1e-15)
    assert ope.estimate("ips", **inputs) == pytest.approx((ips0 + ips1) / 2, abs=1e-15)
    assert ope.estimate("dr", **inputs) == pytest.approx((dr0 + dr1) / 2, abs=1e-15)
    # DM needs no logged actions; IPS no loss model.
    assert ope.estimate(
        "dm", target_probs=inputs["target_probs"], loss_hat=inputs["loss_hat"]
    ) == pytest.approx((dm0 + dm1) / 2)
    kept = {k: v for k, v in inputs.items() if k != "loss_hat"}
    assert ope.estimate("ips", **kept) == pytest.approx(0.25)


def test_dr_on_imputed_vectors_is_mean_of_dr_imputation():
    # DR with the DM imputation as q equals the mean over rows of pi . l_DR, the
    # published simulator's estimate of a policy's loss.
    n, k = 40, 6
    rng = np.random.default_rng(3)
    data = logged.generate_logged(
        jax.random.key(2),
        rng.uniform(size=(n, k)),
        np.zeros((n, 1)),
        np.array(["a", "b", "c", "d"] * 10),
    )
    pi = rng.dirichlet(np.ones(k), size=n)
    value = ope.estimate(
        "dr",
        actions=data.action,
        losses=data.loss,
        propensities=data.propensity,
        target_probs=pi,
        loss_hat=imputation.impute_dm(data),
    )
    assert value == pytest.approx(
        (pi * imputation.impute_dr(data)).sum(1).mean(), abs=1e-12
    )


def test_matches_recorded_open_bandit_pipeline_values():
    # Values printed by obp 0.5.5's DirectMethod, InverseProbabilityWeighting and
    # DoublyRobust .estimate_policy_value on these inputs (action_dist = pi[:, :, None],
    # estimated_rewards_by_reg_model = q[:, :, None]); kept so CI compares without obp.
    inputs = dict(
        actions=np.array([0, 1, 2, 0, 1, 2, 1]),
        losses=np.array([1.0, 0, 1, 1, 0, 0, 1]),
        propensities=np.array([0.2, 0.5, 0.3, 0.9, 0.1, 0.25, 0.6]),
        target_probs=np.array(
            [
                [0.2, 0.3, 0.5],
                [0.6, 0.2, 0.2],
                [1, 0, 0],
                [0.1, 0.1, 0.8],
                [1 / 3, 1 / 3, 1 / 3],
                [0, 0.5, 0.5],
                [0.7, 0.2, 0.1],
            ]
        ),
        loss_hat=np.array(
            [
                [0.1, 0.5, 0.9],
                [0.4, 0.4, 0.2],
                [0.0, 1.0, 0.3],
                [0.8, 0.6, 0.5],
                [0.25, 0.75, 0.5],
                [0.3, 0.2, 0.1],
                [0.9, 0.05, 0.45],
            ]
        ),
    )
    recorded = {
        "dm": 0.40785714285714286,
        "ips": 0.20634920634920637,
        "dr": 0.17626984126984133,
    }
    for method, want in recorded.items():
        assert ope.estimate(method, **inputs) == pytest.approx(want, abs=1e-12), method


def test_matches_open_bandit_pipeline():
    estimators = pytest.importorskip(
        "obp.ope.estimators",
        reason="obp is not importable here (it pins numpy 1.x, Python < 3.10, torch)",
        exc_type=ImportError,
    )
    for seed in range(3):
        inputs = _problem(seed=seed)
        common = dict(
            reward=inputs["losses"],
            action=inputs["actions"],
            action_dist=inputs["target_probs"][:, :, None],
        )
        q = inputs["loss_hat"][:, :, None]
        p = inputs["propensities"]
        expected = {
            "dm": estimators.DirectMethod().estimate_policy_value(
                action_dist=common["action_dist"], estimated_rewards_by_reg_model=q
            ),
            "ips": estimators.InverseProbabilityWeighting().estimate_policy_value(
                pscore=p, **common
            ),
            "dr": estimators.DoublyRobust().estimate_policy_value(
                pscore=p, estimated_rewards_by_reg_model=q, **common
            ),
        }
        for method, want in expected.items():
            got = ope.estimate(method, **inputs)
            assert isinstance(got, float)
            assert got == pytest.approx(float(want), abs=1e-6), method


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(method="snips"), "method must be one of"),
        (dict(target_probs=None), "target_probs .* required"),
        (dict(target_probs=np.ones(4)), r"shape \[n, K\]"),
        (dict(target_probs=np.full((50, 4), 0.3)), "row 0 sums to 1.2"),
        (dict(target_probs=np.full((50, 4), np.nan)), "finite and non-negative"),
        (dict(actions=None), "actions is required"),
        (dict(actions=np.zeros(49, int)), r"actions must have shape \[n\] with n=50"),
        (dict(actions=np.zeros(50)), "actions must be integer"),
        (dict(actions=np.full(50, 4)), r"actions must lie in 0..3"),
        (dict(propensities=np.zeros(50)), r"propensities must lie in \(0, 1\]"),
        (dict(propensities=np.full(50, 1.5)), r"propensities must lie in \(0, 1\]"),
        (dict(losses=np.full(50, np.inf)), "losses has NaN or inf at row 0"),
        (dict(loss_hat=None), "loss_hat .* required for 'dr'"),
        (dict(loss_hat=np.zeros((50, 3))), r"loss_hat must have shape \(50, 4\)"),
        (dict(bootstrap=-1), "bootstrap must be a non-negative int"),
        (dict(bootstrap=10), "needs an explicit key"),
        (dict(confidence=1.0), r"confidence must lie in \(0, 1\)"),
    ],
)
def test_validation(change, match):
    kwargs = dict(method="dr", **_problem())
    kwargs.update(change)
    with pytest.raises(ValueError, match=match):
        ope.estimate(**kwargs)


@pytest.mark.parametrize("method", ope.METHODS)
def test_bootstrap_interval(method):
    inputs = _problem(n=200)
    point = ope.estimate(method, **inputs)
    res = ope.estimate(method, **inputs, bootstrap=500, key=jax.random.key(0))
    assert isinstance(res, ope.Interval)
    assert res.value == point
    assert res.ci_low < res.value < res.ci_high
    # Width ~ 2 * 1.96 * sd / sqrt(n) of the per-round terms.
    sd = ope.round_estimates(method, **inputs).std() / np.sqrt(200)
    assert 2.5 * sd < res.ci_high - res.ci_low < 5.5 * sd
    again = ope.estimate(method, **inputs, bootstrap=500, key=jax.random.key(0))
    assert again == res
    narrow = ope.estimate(
        method, **inputs, bootstrap=500, key=jax.random.key(0), confidence=0.5
    )
    assert res.ci_low < narrow.ci_low < narrow.ci_high < res.ci_high


def _herding_truth(num_per_food: int = 40, k: int = 6):
    # Two foods; within a food the best action depends on the instance, so the
    # per-food average (DM) cannot see what a per-instance target policy gains.
    z = np.linspace(-1, 1, num_per_food)
    base = np.stack(
        [0.5 + 0.4 * z, 0.5 - 0.4 * z, *[np.full_like(z, 0.7)] * (k - 2)], 1
    )
    mean_loss = np.concatenate([base, np.clip(base - 0.2, 0, 1)]).astype(np.float32)
    food = np.repeat([0, 1], num_per_food)
    target = np.full((mean_loss.shape[0], k), 0.1 / (k - 1))
    target[np.arange(mean_loss.shape[0]), mean_loss.argmin(1)] = 0.9
    return mean_loss, food, target


def test_study_rep_matches_estimate():
    # One repetition of the study equals the numpy estimators on the same dataset.
    mean_loss, food, target = _herding_truth()
    n, k = mean_loss.shape
    key = jax.random.key(5)
    values, err = ope._one_rep(
        key,
        jnp.asarray(mean_loss),
        jnp.asarray(food, jnp.int32),
        jnp.asarray(target, jnp.float32),
        2,
    )
    key_action, key_loss = jax.random.split(key)  # the draws _one_rep makes
    action = np.asarray(jax.random.randint(key_action, (n,), 0, k))
    loss = np.asarray(
        jax.random.bernoulli(key_loss, jnp.asarray(mean_loss[np.arange(n), action]))
    )
    data = logged.LoggedData(
        food=np.array(["a", "b"])[food],
        action=action,
        loss=loss.astype(np.float32),
        propensity=np.full(n, 1 / k, np.float32),
        x=np.zeros((n, 0), np.float32),
    )
    dm = imputation.impute_dm(data)
    np.testing.assert_allclose(np.asarray(err[0]) + mean_loss, dm, atol=1e-5)
    np.testing.assert_allclose(
        np.asarray(err[1]) + mean_loss, imputation.impute_dr(data), atol=1e-5
    )
    inputs = dict(
        actions=data.action,
        losses=data.loss,
        propensities=data.propensity,
        target_probs=target,
        loss_hat=dm,
    )
    want = [ope.estimate(m, **inputs) for m in ope.METHODS]
    np.testing.assert_allclose(values, want, atol=1e-5)


def test_study_unbiased_ips_dr_and_biased_dm():
    mean_loss, food, target = _herding_truth()
    res = ope.bias_variance(
        jax.random.key(0),
        mean_loss,
        food,
        target,
        sizes=(200,),
        num_reps=400,
        chunk=100,
    )
    by = {e: i for i, e in enumerate(res["estimator"])}
    assert list(res["num_reps"]) == [400] * 3
    for name in ("ips", "dr"):
        i = by[name]
        assert abs(res["bias"][i]) < 4 * res["bias_se"][i], name
    i = by["dm"]
    # Herding: DM overestimates the loss of a policy that exploits instance
    # differences, by many standard errors.
    assert res["bias"][i] > 10 * res["bias_se"][i] and res["bias"][i] > 0.03
    # DR corrects the imputed vectors' bias (not just the policy value).
    assert res["vec_bias_rms"][by["dr"]] < 0.5 * res["vec_bias_rms"][i]
    assert res["vec_sd"][by["dr"]] > res["vec_sd"][i]
    assert np.isnan(res["vec_bias_rms"][by["ips"]])
    assert (res["rmse"] >= res["sd"] * 0.99).all()


def test_study_validation():
    mean_loss, food, target = _herding_truth()
    with pytest.raises(ValueError, match="mean_loss must lie in"):
        ope.bias_variance(jax.random.key(0), mean_loss + 1, food, target, (10,))
    with pytest.raises(ValueError, match="probability vectors"):
        ope.bias_variance(jax.random.key(0), mean_loss, food, target * 2, (10,))
    with pytest.raises(ValueError, match="food"):
        ope.bias_variance(jax.random.key(0), mean_loss, food[:3], target, (10,))


def test_ips_dr_unbiased_under_nonuniform_logging():
    # Conditional on the rows, IPS and DR (with any fixed loss model, here a wrong
    # one) are unbiased for the target's true expected loss; DM with that model is not.
    n, k = 20000, 4
    rng = np.random.default_rng(7)
    mean_loss = rng.uniform(0.1, 0.9, size=(n, k))
    logging = rng.dirichlet(np.full(k, 2.0), size=n) * 0.9 + 0.1 / k
    target = rng.dirichlet(np.full(k, 0.5), size=n)
    data = logged.generate_logged(
        jax.random.key(3), mean_loss, np.zeros((n, 1)), np.array(["a"] * n), logging
    )
    truth = (target * mean_loss).sum(1).mean()
    wrong = np.full((n, k), 0.2)
    inputs = dict(
        actions=data.action,
        losses=data.loss,
        propensities=data.propensity,
        target_probs=target,
        loss_hat=wrong,
    )
    for method in ("ips", "dr"):
        terms = ope.round_estimates(method, **inputs)
        se = terms.std() / np.sqrt(n)
        assert abs(ope.estimate(method, **inputs) - truth) < 4 * se, method
    dm_error = ope.estimate("dm", **inputs) - truth
    assert abs(dm_error) > 0.1
