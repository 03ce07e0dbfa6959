"""Test-wide JAX settings: strict promotion, persistent compilation cache, a key."""

import os

import jax
import pytest

jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")
# Compiled programs are shared across test runs (MJX compiles take 15-40 s on CPU).
jax.config.update(
    "jax_compilation_cache_dir",
    os.environ.get(
        "MJX_BITE_JAX_CACHE",
        os.path.join(
            os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")),
            "mjx_bite",
            "jax",
        ),
    ),
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def pytest_addoption(parser):
    parser.addoption(
        "--all", action="store_true", default=False, help="run on the full food list"
    )


@pytest.fixture
def key():
    return jax.random.key(0)


@pytest.fixture(params=["eager", "jit"])
def jit(request):
    """Runs pure units both unjitted and jitted (chex variants without a TestCase)."""
    return (lambda f: f) if request.param == "eager" else jax.jit


def assert_figure(path, width: int, height: int) -> None:
    """A PNG of exactly width x height pixels that is not one flat colour."""
    import matplotlib.image

    image = matplotlib.image.imread(path)
    assert image.shape[:2] == (height, width), image.shape
    rgb = image[..., :3]
    assert float(rgb.std()) > 0.01, "blank figure"
    assert (rgb < 0.5).mean() > 0.001, "nothing drawn"  # some dark ink: lines, text
