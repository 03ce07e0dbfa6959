"""Configs -> typed, validated specs: the one place that reads ConfigDicts.

Each function raises ValueError naming the bad field before any compute; the
library below takes only the NamedTuples built here.
"""

from __future__ import annotations

import inspect
from typing import Any, NamedTuple

import numpy as np

from mjx_bite import bandits, envs
from mjx_bite.constants import BACKGROUNDS
from mjx_bite.envs.table import SAMPLINGS
from mjx_bite.inputs import SimSpec, check_dims


def _typed_like(default: Any, value: Any) -> Any:
    """value converted to the type of a NamedTuple field's default."""
    if isinstance(default, bool):
        return bool(value)
    if isinstance(default, int | float | str):
        return type(default)(value)
    if isinstance(default, tuple) and default:
        return tuple(_typed_like(default[0], v) for v in value)
    if isinstance(default, tuple):
        return tuple(value)
    return value


def fill(spec_type: type, cfg: Any, where: str, nested: dict | None = None) -> Any:
    """A spec_type NamedTuple from the fields of cfg (defaults where absent).

    Args:
      spec_type: NamedTuple class whose defaults are the default config.
      cfg: ConfigDict (or mapping) of fields; a key spec_type lacks is an error.
      where: the config path, for error messages (e.g. "env").
      nested: field -> builder(cfg[field]) for fields holding a spec of their own.
    """
    nested = nested or {}
    unknown = sorted(set(cfg.keys()) - set(spec_type._fields))
    if unknown:
        raise ValueError(
            f"{where}: unknown field(s) {unknown}; {where} has {spec_type._fields}"
        )
    values = {}
    for name in spec_type._fields:
        if name not in cfg:
            continue
        if name in nested:
            values[name] = nested[name](cfg[name])
        else:
            values[name] = _typed_like(spec_type._field_defaults.get(name), cfg[name])
    return spec_type(**values)


def background_physics(config: Any) -> dict:
    """The config's per-background contact physics (library default if absent)."""
    from mjx_bite.sim import scene as scene_lib

    entries = config.get("background_physics")
    if entries is None:
        return scene_lib.DEFAULT_BACKGROUNDS
    return scene_lib.make_backgrounds(entries.to_dict())


def controller(config: Any):
    """The sim config's controller (`controller`, `until_touch`), validated.

    Returns:
      None (the position-controlled insertion) or a sim.Controller.
    """
    from mjx_bite.sim import controller as controller_lib

    entries = config.get("until_touch")
    return controller_lib.make_controller(
        str(config.get("controller", "position")),
        {} if entries is None else entries.to_dict(),
        foods=tuple(config.foods),
    )


def sim_spec(config: Any) -> SimSpec:
    """Sim ConfigDict (configs/sim.py) -> SimSpec (TableSpec, library, SimParams)."""
    from mjx_bite import outcomes, sim
    from mjx_bite.sim import backend as sim_backend
    from mjx_bite.sim import scene as scene_lib
    from mjx_bite.sim import skewer

    if config.mode not in sim.FORK_MODES:
        raise ValueError(f"mode must be one of {sim.FORK_MODES}, got {config.mode!r}")
    if int(config.chunk_size) < 1:
        raise ValueError("chunk_size must be >= 1")
    backend = sim_backend.check_backend(str(config.get("backend", "jax")))
    library = sim.make_library(config.library.to_dict())
    spec = outcomes.TableSpec(
        scene=sim.SceneSpec(
            mode=config.mode,
            dt=float(config.dt),
            iterations=int(config.iterations),
            ls_iterations=int(config.ls_iterations),
            backend=backend,
        ),
        foods=tuple(config.foods),
        backgrounds=tuple(config.backgrounds),
        num_instances=int(config.num_instances),
        num_seeds=int(config.num_seeds),
        seed=int(config.seed),
        split_shapes=bool(config.get("split_shapes", False)),
    )
    params = skewer.SimParams(
        backgrounds=scene_lib.background_arrays(background_physics(config)),
        tip_resistance=skewer.check_tip_resistance(
            config.get("tip_resistance", "axial")
        ),
        controller=controller(config),
    )
    return SimSpec(spec, library, params, int(config.chunk_size))


def featurizer_spec(config: Any):
    """Featurizer ConfigDict (configs/featurizer.py) -> FeaturizerSpec."""
    from mjx_bite.perception import pipeline, render, train

    return pipeline.FeaturizerSpec(
        dims=tuple(int(d) for d in config.dims),
        unseen=tuple(str(f) for f in config.unseen),
        test_fraction=float(config.test_fraction),
        seed=int(config.seed),
        render=fill(render.RenderParams, config.render, "featurizer.render"),
        train=fill(train.TrainConfig, config.train, "featurizer.train"),
        render_chunk=int(config.render_chunk),
        alternatives=bool(config.alternatives),
        views=int(config.get("views", 1)),
    )


class ProtocolSpec(NamedTuple):
    """Typed settings of the robot protocol (configs/protocol.py)."""

    phases: tuple  # 4 x (food, attempts)
    learners: tuple  # protocol.Learner settings
    dim: int
    reg: float
    num_seeds: int
    seed: int
    backgrounds: tuple[str, ...]
    prior_form: str  # "weighted" | "marginal" | "published" | "none" (no warm start)
    prior_strength: float  # attempts per arm the prior weighs as (inf: as logged)
    prior_rows: int
    sampling: str  # "pass" (fresh items) or "replacement"
    memory_budget: int | None
    sim: SimSpec | None = None
    featurizer: Any = None  # FeaturizerSpec or None
    frontier: Any = None  # frontier.FrontierSetup, or None (no frontier)


def protocol_spec(config: Any) -> ProtocolSpec:
    """Protocol ConfigDict -> ProtocolSpec; raises ValueError before compute."""
    from mjx_bite import protocol

    phases = protocol.check_phases([(str(f), int(n)) for f, n in config.phases])
    prior_form, strength = prior_settings(config.prior, "prior")
    sampling = str(config.sampling)
    if sampling not in SAMPLINGS:
        raise ValueError(f"sampling must be one of {SAMPLINGS}, got {sampling!r}")
    learners = _learners(config.learners, strength, float(config.reg), "learners")
    if not learners:
        raise ValueError("learners: at least one learner setting is needed")
    dim = int(config.dim)
    if "featurizer" in config:
        check_dims((dim,), config.featurizer.dims, "protocol.dim")
    bad = [b for b in config.backgrounds if b not in BACKGROUNDS]
    if bad:
        raise ValueError(f"backgrounds: unknown {bad}; expected {BACKGROUNDS}")
    if int(config.num_seeds) < 1:
        raise ValueError(f"num_seeds must be >= 1, got {config.num_seeds}")
    if int(config.prior_rows_per_instance) < 1:
        raise ValueError("prior_rows_per_instance must be >= 1")
    return ProtocolSpec(
        phases=phases,
        learners=learners,
        dim=dim,
        reg=float(config.reg),
        num_seeds=int(config.num_seeds),
        seed=int(config.seed),
        backgrounds=tuple(str(b) for b in config.backgrounds),
        prior_form=prior_form,
        prior_strength=strength,
        prior_rows=int(config.prior_rows_per_instance),
        sampling=sampling,
        memory_budget=int(float(config.memory_budget_gb) * 1024**3) or None,
        sim=sim_spec(config.sim) if "sim" in config else None,
        featurizer=featurizer_spec(config.featurizer)
        if "featurizer" in config
        else None,
        frontier=_frontier(config.frontier, float(config.reg))
        if "frontier" in config and tuple(config.frontier.forms)
        else None,
    )


def _learners(configs: Any, strength: float, reg: float, where: str) -> tuple:
    """protocol.Learner settings, each validated by name."""
    from mjx_bite import protocol

    learners = tuple(
        protocol.Learner(
            str(lr.algorithm),
            float(lr.alpha),
            float(lr.epsilon),
            float(lr.get("gamma", 1.0)),  # dlinucb / degreedy only
            float(lr.get("strength", strength)),  # the prior's weight
        )
        for lr in configs
    )
    for lr in learners:
        check_algorithm(lr.algorithm, where)
        bandits.validate_hyper(lr.alpha, reg, lr.epsilon, lr.gamma, lr.strength)
    return learners


def _frontier(config: Any, reg: float):
    """frontier.FrontierSetup of the protocol config's `frontier` block."""
    from mjx_bite import frontier

    forms = tuple(str(f) for f in config.forms)
    for form in forms:
        if form not in bandits.PRIOR_FORMS:
            raise ValueError(
                f"frontier.forms: unknown {form!r}; choose from {bandits.PRIOR_FORMS}"
            )
    strengths = tuple(float(s) for s in config.strengths)
    if not strengths:
        raise ValueError("frontier.strengths: at least one strength is needed")
    bandits.validate_hyper(strength=np.asarray(strengths))
    learners = _learners(config.learners, float("inf"), reg, "frontier.learners")
    if not learners:
        raise ValueError("frontier.learners: at least one learner setting is needed")
    if int(config.num_seeds) < 2:
        raise ValueError(f"frontier.num_seeds must be >= 2, got {config.num_seeds}")
    return frontier.FrontierSetup(forms, strengths, learners, int(config.num_seeds))


def prior_settings(prior: Any, where: str) -> tuple[str, float]:
    """(form, strength) of a config's warm start (its one flag: form "none" is off).

    form: "weighted" (logged rows weighted 1/p, as the updates), "marginal" (the
    same rows on the bias feature alone: each action's failure rate), "published"
    (the original code's warm start) or "none"; strength: the prior's weight in
    attempts per arm (inf: as built). Raises ValueError naming a bad value.
    """
    form = str(prior.form)
    if form not in bandits.PRIOR_FORMS:
        raise ValueError(
            f"{where}.form: unknown {form!r}; choose from {bandits.PRIOR_FORMS}"
        )
    strength = float(prior.strength)
    if not strength > 0:
        raise ValueError(
            f"{where}.strength must be > 0 (inf keeps the prior), got {strength}"
        )
    return form, strength


def check_algorithm(name: str, where: str) -> None:
    """A registered learner name, or ValueError naming the known ones."""
    if name not in bandits.ALGORITHMS:
        raise ValueError(
            f"{where}: unknown algorithm {name!r}; "
            f"choose from {sorted(bandits.ALGORITHMS)}"
        )


def env_spec(cfg: Any, dims: tuple[int, ...], num_arms: int, horizon: int) -> Any:
    """The environment's typed spec from base.env, validated for every d of dims."""
    name = str(cfg.get("name", ""))
    entry = envs.entry(name)
    # A field of another environment is a leftover of the config's default env
    # (e.g. `synthetic`'s pool_size after --config.base.env.name=logged):
    # ignored. A field that no environment has is an error (fill).
    others = {f for e in envs.REGISTRY.values() for f in e.spec._fields}
    fields = {
        k: v
        for k, v in cfg.items()
        if k != "name" and (k in entry.spec._fields or k not in others)
    }
    spec = fill(
        entry.spec,
        fields,
        f"env ({name})",
        nested=dict(sim=sim_spec, featurizer=featurizer_spec),
    )
    entry.validate(spec, dims, num_arms, horizon)
    return spec


class SweepSpec(NamedTuple):
    """Typed sweep settings (a sweeps/*.py config)."""

    algorithms: tuple[str, ...]
    axes: dict  # hyperparameter name -> values (the dim axis is `dims`)
    dims: tuple[int, ...]
    num_seeds: int
    seed: int
    horizon: int
    num_arms: int
    hyper: Any  # bandits.Hyper of the values an axis does not set
    options: dict  # static learner options (factory keywords)
    prior_form: str  # the environment's warm start (bandits.PRIOR_FORMS)
    env_name: str
    env: Any  # the environment's spec (envs.REGISTRY[env_name].spec)
    chunk_size: int | None
    memory_budget: int | None
    num_checkpoints: int
    plot_top: int


def sweep_spec(cfg: Any) -> SweepSpec:
    """Sweep ConfigDict -> SweepSpec; raises ValueError naming the first bad field."""
    for name in cfg.algorithms:
        check_algorithm(name, "algorithms")
    dims = tuple(cfg.axes.get("dim", (cfg.base.dim,)))
    for d in dims:
        if not (isinstance(d, int) and d >= 1):
            raise ValueError(f"dim must be a positive integer, got {d!r}")
    if int(cfg.base.horizon) < 1:
        raise ValueError(f"horizon must be >= 1, got {cfg.base.horizon}")
    if int(cfg.num_seeds) < 1:
        raise ValueError(f"num_seeds must be >= 1, got {cfg.num_seeds}")
    hp = cfg.base.hparams
    prior_form, strength = prior_settings(cfg.base.prior, "base.prior")
    hyper = bandits.Hyper(
        alpha=float(hp.alpha),
        reg=float(hp.reg),
        epsilon=float(hp.epsilon),
        gamma=float(hp.get("gamma", 1.0)),
        strength=strength,  # axes.strength sweeps it
    )
    bandits.validate_hyper(*hyper)
    axes = _hyper_axes(cfg)
    for name in cfg.algorithms:  # static options (e.g. update_form): no tracing
        for d in dims:
            bandits.make_for_runner(
                name,
                int(cfg.base.num_arms),
                d,
                gammas=_gammas(axes, hyper),
                **_factory_options(name, cfg.base.options),
            )
    for name, values in axes.items():
        bandits.validate_hyper(**{name: np.asarray(values, np.float64)})
    num_arms, horizon = int(cfg.base.num_arms), int(cfg.base.horizon)
    return SweepSpec(
        algorithms=tuple(str(a) for a in cfg.algorithms),
        axes=axes,
        dims=dims,
        num_seeds=int(cfg.num_seeds),
        seed=int(cfg.seed),
        horizon=horizon,
        num_arms=num_arms,
        hyper=hyper,
        options=cfg.base.options.to_dict(),
        prior_form=prior_form,
        env_name=str(cfg.base.env.name),
        env=env_spec(cfg.base.env, dims, num_arms, horizon),
        chunk_size=int(cfg.chunk_size) or None,
        memory_budget=int(cfg.memory_budget_gb * 1024**3) or None,
        num_checkpoints=int(cfg.num_checkpoints),
        plot_top=int(cfg.plot_top),
    )


def _gammas(axes: dict, hyper: Any) -> tuple[float, ...]:
    return tuple(float(g) for g in axes.get("gamma", (hyper.gamma,)))


def gammas_of(spec: SweepSpec) -> tuple[float, ...]:
    """The discounts a sweep's learners share a program with (axis or base)."""
    return _gammas(spec.axes, spec.hyper)


def _hyper_axes(cfg: Any) -> dict[str, tuple]:
    return {k: tuple(v) for k, v in cfg.axes.items() if k != "dim"}


def _factory_options(name: str, options: Any) -> dict:
    params = inspect.signature(bandits.ALGORITHMS[name][0]).parameters
    return {k: v for k, v in options.items() if k in params}


def factory_options(name: str, options: dict) -> dict:
    """The static options of `options` that the algorithm's factory takes."""
    return _factory_options(name, options)
