"""Training the SPANet-style featurizer with optax on seen foods' instances.

Targets per instance come from the outcome table: the success rate of each of
the 6 actions over the table's noise seeds, and the major-axis endpoints in
crop units. The loss is the binary cross-entropy of the success logits against
those (soft) rates plus ``endpoint_weight`` times the squared endpoint error,
taken over the better of the two endpoint orders (the axis has no direction),
plus ``food_weight`` times the cross-entropy of the food-identity head (see
spanet.py; only the training loss reads that head). With ``dropout`` > 0 both
heads read the features through inverted dropout during training; applying a
network never drops anything.
A width d costs one jitted training-step program whatever the epoch count.
On CPU, minibatches are stepped from Python rather than by ``lax.scan``: on
XLA:CPU the convolutions inside a while loop ran ~6x slower (47 vs 8 ms per step
of 32 crops measured on the 2-core CPU), and one dispatch per step is negligible.
On an accelerator the opposite holds: a step of 32 crops is far shorter than its
dispatch (an H100 spent 0.5-0.6 s per epoch of 72 steps), so there one jitted
``lax.scan`` runs a whole epoch (one dispatch per epoch, the same steps and keys).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_bite.perception import spanet

# Bump whenever a change to this module changes the networks it trains: it is
# part of the network cache key.
TRAIN_REVISION = 2


class TrainConfig(NamedTuple):
    """Typed training settings; the defaults are configs/featurizer.py's `train`."""

    epochs: int = 150
    batch_size: int = 32
    learning_rate: float = 4e-3
    endpoint_weight: float = 1.0
    channels: tuple[int, ...] = (16, 32, 32)
    hidden: int = 256
    food_weight: float = 2.0  # weight of the food-identity term (0: plain SPANet)
    clip_norm: float = 1.0  # global gradient-norm clip (0: none)
    # share of each food's training instances kept out of the gradient steps to
    # pick the epoch whose weights are returned (early stopping; 0: the last)
    val_fraction: float = 0.0
    dropout: float = 0.5  # training-time dropout on the d features (0: none)


class Targets(NamedTuple):
    """Per-instance training targets ([N]-leading)."""

    success: np.ndarray  # [N, 6] float32 success rate over valid seeds
    endpoints: np.ndarray  # [N, 4] float32 major-axis endpoints, crop units
    food: np.ndarray  # [N] int32 class among the training foods (0..C-1)


class TrainResult(NamedTuple):
    """A trained network and its curves."""

    net: spanet.SpaNet
    train_loss: np.ndarray  # [epochs] float32 mean minibatch loss
    heldout_mae: np.ndarray  # [epochs] float32 success MAE on held-out crops
    val_mae: np.ndarray  # [epochs] float32 success MAE on the validation crops
    best_epoch: int  # 1-based epoch whose weights ``net`` holds


def check_config(cfg: TrainConfig) -> None:
    """Raises ValueError naming the first bad training setting."""
    if cfg.epochs < 1 or cfg.batch_size < 1:
        raise ValueError(f"epochs and batch_size must be >= 1, got {cfg}")
    if not 0.0 <= cfg.dropout < 1.0:
        raise ValueError(f"train.dropout must be in [0, 1), got {cfg.dropout}")
    if not 0.0 <= cfg.val_fraction < 1.0:
        raise ValueError(
            f"train.val_fraction must be in [0, 1), got {cfg.val_fraction}"
        )


def endpoint_targets(
    half_size: np.ndarray,
    yaw: np.ndarray,
    xy: np.ndarray,
    centre: np.ndarray,
    crop_half_width: float,
) -> np.ndarray:
    """Major-axis endpoints [N, 4] in crop units from item geometry.

    Args:
      half_size: [N, 3] m, axis 0 = major axis.
      yaw: [N] rad.
      xy: [N, 2] item centres.
      centre: [N, 2] crop centres (camera axis on the plate).
      crop_half_width: m covered either side of the crop centre.
    """
    axis = np.stack([np.cos(yaw), np.sin(yaw)], -1) * half_size[:, :1]
    rel = (xy - centre)[:, None, :] + np.stack([axis, -axis], 1)  # [N, 2, 2]
    return (rel / crop_half_width).reshape(-1, 4).astype(np.float32)


def split_instances(
    key: jax.Array, food: np.ndarray, seen: np.ndarray, test_fraction: float
) -> np.ndarray:
    """Train/test labels [N] (unicode): a keyed per-food split of seen foods.

    Each seen food keeps round(test_fraction * n_food) of its instances (at
    least one when it has two or more) as "test"; every instance of an unseen
    food is "test", so no unseen crop ever enters training.
    """
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
    food = np.asarray(food)
    noise = np.asarray(jax.random.uniform(key, (food.size,)))
    split = np.full(food.size, "test", dtype="<U5")
    for f in np.unique(food[seen]):
        idx = np.nonzero((food == f) & seen)[0]
        order = idx[np.argsort(noise[idx])]
        num_test = int(round(test_fraction * idx.size))
        num_test = max(num_test, 1) if idx.size >= 2 else 0
        split[order[num_test:]] = "train"
    return split


@functools.cache
def _optimizer(
    learning_rate: float, total_steps: int, clip_norm: float = 0.0
) -> optax.GradientTransformation:
    # cached so repeated calls hand jit the same (static) object. The step size
    # decays to zero over the run (cosine): with a few hundred crops and 0/1
    # targets a constant rate keeps the last epochs hopping around the minimum,
    # and where training stops would then decide the held-out error.
    schedule = optax.cosine_decay_schedule(learning_rate, max(total_steps, 1))
    if clip_norm > 0:
        return optax.chain(optax.clip_by_global_norm(clip_norm), optax.adam(schedule))
    return optax.adam(schedule)


class _LossSettings(NamedTuple):
    """Static loss settings (hashable: part of the step program)."""

    endpoint_weight: float
    food_weight: float
    dropout: float  # share of features zeroed before the heads (0: none)


def dropout(key: jax.Array, feats: jax.Array, rate: float) -> jax.Array:
    """Inverted dropout: zeroes each entry with probability ``rate`` (static) and
    scales the rest by 1 / (1 - rate), so the expectation is ``feats``."""
    if rate <= 0:
        return feats
    keep = jax.random.bernoulli(key, 1.0 - rate, feats.shape)
    return jnp.where(keep, feats / (1.0 - rate), 0.0)


def _loss(params, static, key, rgbd, targets: Targets, settings: _LossSettings):
    net = eqx.combine(params, static)
    # dropout on the d features the heads read, in training only: the features
    # the bandits see are the whole, unscaled layer
    feats = dropout(key, jax.vmap(net.features)(rgbd), settings.dropout)
    out = jax.vmap(net.heads)(feats)
    # NaN rates (no valid seed) carry no target
    known = ~jnp.isnan(targets.success)
    rate = jnp.where(known, targets.success, 0.5)
    bce = optax.sigmoid_binary_cross_entropy(out.success_logits, rate)
    bce = jnp.where(known, bce, 0.0)
    pred = out.endpoints.reshape(-1, 2, 2)
    true = targets.endpoints.reshape(-1, 2, 2)
    direct = jnp.sum(jnp.square(pred - true), axis=(1, 2))
    swapped = jnp.sum(jnp.square(pred - true[:, ::-1]), axis=(1, 2))
    ends = jnp.minimum(direct, swapped)
    loss = jnp.mean(jnp.sum(bce, -1)) + settings.endpoint_weight * jnp.mean(ends)
    if out.food_logits.shape[-1] > 0:
        ce = optax.softmax_cross_entropy_with_integer_labels(
            out.food_logits, targets.food
        )
        loss = loss + settings.food_weight * jnp.mean(ce)
    return loss


def _augment(key: jax.Array, rgbd: jax.Array, endpoints: jax.Array):
    """A random symmetry of the square crop (flips, transpose) and its endpoints.

    Rows follow +y and columns +x (render.py), so a column flip negates x, a
    row flip negates y and a transpose swaps them.
    """
    flip_x, flip_y, swap = jax.random.bernoulli(key, 0.5, (3,))
    pts = endpoints.reshape(2, 2)
    rgbd = jnp.where(flip_x, rgbd[:, ::-1], rgbd)
    pts = jnp.where(flip_x, pts * jnp.array([[-1.0, 1.0]]), pts)
    rgbd = jnp.where(flip_y, rgbd[::-1], rgbd)
    pts = jnp.where(flip_y, pts * jnp.array([[1.0, -1.0]]), pts)
    rgbd = jnp.where(swap, jnp.transpose(rgbd, (1, 0, 2)), rgbd)
    pts = jnp.where(swap, pts[:, ::-1], pts)
    return rgbd, pts.reshape(4)


def _step_body(params, static, optimizer, settings, opt_state, key, data, targets, idx):
    # The minibatch is gathered here, from the whole training set on the device,
    # so a step is one dispatch that sends only idx [B].
    rgbd = data[idx]
    targets = jax.tree.map(lambda a: a[idx], targets)
    # the dropout key is split off only when used, so dropout 0 trains exactly
    # the networks it did before dropout existed
    k_aug, k_drop = jax.random.split(key) if settings.dropout > 0 else (key, key)
    keys = jax.random.split(k_aug, rgbd.shape[0])
    rgbd, ends = jax.vmap(_augment)(keys, rgbd, targets.endpoints)
    targets = targets._replace(endpoints=ends)
    loss, grads = jax.value_and_grad(_loss)(
        params, static, k_drop, rgbd, targets, settings
    )
    with jax.numpy_dtype_promotion("standard"):  # optax mixes int32 counts in
        updates, opt_state = optimizer.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, loss


_step = jax.jit(_step_body, static_argnums=(1, 2, 3))


@functools.partial(jax.jit, static_argnums=(1, 2, 3))
def _epoch(
    params, static, optimizer, settings, opt_state, keys, data, targets, batches
):
    """All of an epoch's steps in one program: keys [S], batches [S, B] int."""

    def body(carry, xs):
        params, opt_state = carry
        key, idx = xs
        params, opt_state, loss = _step_body(
            params, static, optimizer, settings, opt_state, key, data, targets, idx
        )
        return (params, opt_state), loss

    (params, opt_state), loss = jax.lax.scan(body, (params, opt_state), (keys, batches))
    return params, opt_state, loss


@functools.partial(jax.jit, static_argnums=1)
def _heldout_mae(params, static, rgbd, success):
    out = spanet.predict(eqx.combine(params, static), rgbd)
    err = jnp.abs(jax.nn.sigmoid(out.success_logits) - success)
    known = ~jnp.isnan(success)
    count = jnp.maximum(jnp.sum(known.astype(jnp.float32)), 1.0)
    return jnp.sum(jnp.where(known, err, 0.0)) / count


def train_spanet(
    key: jax.Array,
    dim: int,
    rgbd: np.ndarray,
    targets: Targets,
    cfg: TrainConfig,
    heldout: tuple[np.ndarray, np.ndarray] | None = None,
    progress: Callable[[int], None] | None = None,
    scan_epochs: bool | None = None,
    validation: tuple[np.ndarray, np.ndarray] | None = None,
) -> TrainResult:
    """Trains one network of feature width ``dim`` on training crops only.

    Args:
      key: typed PRNG key (initialisation and minibatch order).
      dim: feature width d.
      rgbd: [N_train, R, R, 4] float32 training crops.
      targets: Targets of the same N_train instances.
      cfg: training settings.
      heldout: optional (rgbd [M, R, R, 4], success [M, 6]) for the curve
        only: it never selects anything.
      progress: optional callback called with 1 after every epoch.
      scan_epochs: run each epoch as one ``lax.scan`` program (same steps and
        keys; None: on accelerators, not on CPU; see the module docstring).
      validation: optional (rgbd [V, R, R, 4], success [V, 6]) of instances
        outside ``rgbd``: the weights of the epoch with the lowest success MAE
        on them are returned (early stopping). None: the last epoch's.

    Returns:
      TrainResult with the trained network and per-epoch curves.
    """
    num = int(rgbd.shape[0])
    if num < 1:
        raise ValueError("no training crops (every food unseen or no instances)")
    check_config(cfg)
    k_init, k_train = jax.random.split(key)
    num_foods = int(np.max(targets.food)) + 1 if cfg.food_weight > 0 else 0
    net = spanet.SpaNet(
        k_init, dim, rgbd.shape[1], cfg.channels, cfg.hidden, num_foods=num_foods
    )
    flat = rgbd.reshape(-1, rgbd.shape[-1])
    net = spanet.with_input_stats(net, flat.mean(0), flat.std(0))
    params, static = eqx.partition(net, eqx.is_inexact_array)
    batch_size = min(cfg.batch_size, num)
    optimizer = _optimizer(
        cfg.learning_rate, cfg.epochs * (num // batch_size), cfg.clip_norm
    )
    opt_state = optimizer.init(params)
    data = jnp.asarray(rgbd)
    tgt = Targets(
        jnp.asarray(targets.success, jnp.float32),
        jnp.asarray(targets.endpoints, jnp.float32),
        jnp.asarray(targets.food, jnp.int32),
    )
    settings = _LossSettings(
        float(cfg.endpoint_weight), float(cfg.food_weight), float(cfg.dropout)
    )
    losses, maes, val_maes = [], [], []
    held = None  # moved to the device once, not every epoch
    if heldout is not None and len(heldout[0]):
        held = (jnp.asarray(heldout[0]), jnp.asarray(heldout[1], jnp.float32))
    val = None
    if validation is not None and len(validation[0]):
        val = (jnp.asarray(validation[0]), jnp.asarray(validation[1], jnp.float32))
    # None until a finite validation MAE is seen: then the last epoch's weights
    best_params, best_mae, best_epoch = None, np.inf, cfg.epochs
    num_batches = num // batch_size
    if scan_epochs is None:
        scan_epochs = jax.default_backend() != "cpu"
    for k_epoch in jax.random.split(k_train, cfg.epochs):
        k_perm, k_aug = jax.random.split(k_epoch)
        perm = jax.random.permutation(k_perm, num)  # on the device
        batches = perm[: num_batches * batch_size].reshape(num_batches, batch_size)
        aug_keys = jax.random.split(k_aug, num_batches)
        if scan_epochs:  # the order never leaves the device: no sync per epoch
            params, opt_state, epoch_loss = _epoch(
                params, static, optimizer, settings, opt_state, aug_keys, data, tgt,
                batches,
            )  # fmt: skip
        else:
            epoch_loss = []
            for idx, k_step in zip(np.asarray(batches), aug_keys):  # a step a batch
                params, opt_state, loss = _step(
                    params, static, optimizer, settings, opt_state, k_step, data, tgt,
                    idx,
                )  # fmt: skip
                epoch_loss.append(loss)
            epoch_loss = jnp.stack(epoch_loss)
        losses.append(jnp.mean(epoch_loss))
        if held is not None:
            maes.append(_heldout_mae(params, static, *held))
        if val is not None:
            val_maes.append(_heldout_mae(params, static, *val))
            # one host sync per epoch; the arrays are immutable, so keeping the
            # reference is the snapshot
            if float(val_maes[-1]) < best_mae:
                best_params, best_mae = params, float(val_maes[-1])
                best_epoch = len(val_maes)
        if progress is not None:
            progress(1)
    if best_params is None:
        best_params = params

    def curve(values):
        return (
            np.asarray(jnp.stack(values), np.float32)
            if values
            else np.zeros(0, np.float32)
        )

    return TrainResult(
        net=eqx.combine(best_params, static),
        train_loss=curve(losses),
        heldout_mae=curve(maes),
        val_mae=curve(val_maes),
        best_epoch=int(best_epoch),
    )


@functools.partial(jax.jit, static_argnums=1)
def _apply(params, static, rgbd):
    out = spanet.predict(eqx.combine(params, static), rgbd)
    return out.features, jax.nn.sigmoid(out.success_logits)


def apply_spanet(
    net: spanet.SpaNet, rgbd: np.ndarray, chunk_size: int = 256
) -> tuple[np.ndarray, np.ndarray]:
    """Features [N, d] and predicted success rates [N, 6] in fixed-size chunks."""
    params, static = eqx.partition(net, eqx.is_inexact_array)
    num = int(rgbd.shape[0])
    feats, preds = [], []
    for start in range(0, num, chunk_size):
        idx = np.minimum(np.arange(start, start + chunk_size), num - 1)
        f, p = _apply(params, static, jnp.asarray(rgbd[idx]))
        keep = min(chunk_size, num - start)
        feats.append(np.asarray(f)[:keep])
        preds.append(np.asarray(p)[:keep])
    if not feats:
        return np.zeros((0, net.dim), np.float32), np.zeros((0, 6), np.float32)
    return np.concatenate(feats), np.concatenate(preds)
