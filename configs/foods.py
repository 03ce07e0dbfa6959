"""Food library: physical parameters of every food.

Each entry is physical parameters only (see mjx_bite/sim/foods.py FoodSpec):
shape class, nominal half-sizes in m (axis 0 = major axis), density kg/m^3,
item-plate friction, and the tine-food model's strengths: tip cutting
pressure pen_pressure (Pa), shaft shear (holding) stress shaft_shear (Pa),
lateral bearing pressure bearing (Pa), support coefficient (axial holding per
unit lateral load on the tines, the wrap-around friction of soft flesh), and
damage_len (m of lateral tine travel through the flesh that destroys the
grip). Per instance, half-sizes vary uniformly by +-size_spread and the
strengths log-normally with sigma strength_spread (0.4 unless an entry says
otherwise).

Calibration status and fit history: docs/calibration.md. The entries below are
fitted under the position-controlled insertion; `get_config("until_touch")` is
the library refitted under the robot's until-touch controller: the same entries
with the fitted fields of configs/fits/until_touch.json (scripts/calibrate.py's
output) in place.
"""

import json
import pathlib

from ml_collections import config_dict

# library variant -> the calibration fit laid over FOODS (None: FOODS as written)
FITS = {None: None, "until_touch": "fits/until_touch.json"}

FOODS = {
    "apple": dict(
        shape="box",
        half_size=(0.022, 0.0085, 0.01),
        density=840.0,
        friction=0.8283,
        pen_pressure=2.177e05,
        shaft_shear=698.3,
        bearing=1.304e05,
        support=0.2259,
        damage_len=0.008152,
    ),
    "banana": dict(
        shape="ellipsoid",
        half_size=(0.016, 0.015, 0.008),
        density=950.0,
        friction=0.1712,
        pen_pressure=5.361e04,
        shaft_shear=153.9,
        bearing=3.309e04,
        support=0.9326,
        damage_len=0.005391,
    ),
    "bell_pepper": dict(
        shape="box",
        half_size=(0.02, 0.008, 0.003),
        density=600.0,
        friction=0.1419,
        pen_pressure=1.353e06,
        shaft_shear=597.3,
        bearing=6628.0,
        support=0.1595,
        damage_len=0.0208,
    ),
    "broccoli": dict(
        shape="ellipsoid",
        half_size=(0.018, 0.015, 0.014),
        density=380.0,
        friction=0.1109,
        pen_pressure=3.917e05,
        shaft_shear=2188.0,
        bearing=9.166e04,
        support=0.8336,
        damage_len=0.04833,
    ),
    "cantaloupe": dict(
        shape="box",
        half_size=(0.015, 0.013, 0.012),
        density=940.0,
        friction=0.3239,
        pen_pressure=2.119e06,
        shaft_shear=5438.0,
        bearing=2.031e05,
        support=3.055,
        damage_len=0.03418,
    ),
    "carrot": dict(
        shape="capsule",
        half_size=(0.025, 0.006, 0.006),
        density=1030.0,
        friction=0.9246,
        pen_pressure=1.796e07,
        shaft_shear=685.2,
        bearing=4.609e05,
        support=0.3977,
        damage_len=0.003021,
    ),
    "cauliflower": dict(
        shape="ellipsoid",
        half_size=(0.017, 0.015, 0.013),
        density=450.0,
        friction=0.5344,
        pen_pressure=8.944e05,
        shaft_shear=410.3,
        bearing=1.194e05,
        support=0.3301,
        damage_len=0.04929,
    ),
    "celery": dict(
        shape="box",
        half_size=(0.025, 0.007, 0.005),
        density=950.0,
        friction=0.5535,
        pen_pressure=1.329e06,
        shaft_shear=1184.0,
        bearing=2.549e05,
        support=0.0597,
        damage_len=0.02457,
    ),
    "cherry_tomato": dict(
        shape="ellipsoid",
        half_size=(0.012, 0.012, 0.011),
        density=1000.0,
        friction=0.4088,
        pen_pressure=8.012e05,
        shaft_shear=382.3,
        bearing=4.806e04,
        support=1.771,
        damage_len=0.002441,
    ),
    "grape": dict(
        shape="ellipsoid",
        half_size=(0.011, 0.009, 0.009),
        density=1080.0,
        friction=0.1262,
        pen_pressure=7.876e05,
        shaft_shear=389.5,
        bearing=2.006e05,
        support=0.06234,
        damage_len=0.02863,
    ),
    "honeydew": dict(
        shape="box",
        half_size=(0.015, 0.013, 0.012),
        density=950.0,
        friction=0.2041,
        pen_pressure=2.821e06,
        shaft_shear=4082.0,
        bearing=1.565e06,
        support=0.1071,
        damage_len=0.02311,
    ),
    "kale": dict(
        shape="box",
        half_size=(0.025, 0.02, 0.003),
        density=300.0,
        friction=0.1985,
        pen_pressure=5.166e05,
        shaft_shear=348.6,
        bearing=3.492e04,
        support=0.2209,
        damage_len=0.001185,
    ),
    "kiwi": dict(
        shape="ellipsoid",
        half_size=(0.016, 0.014, 0.008),
        density=1040.0,
        friction=0.2927,
        pen_pressure=1.056e06,
        shaft_shear=442.8,
        bearing=2.387e04,
        support=0.5169,
        damage_len=0.06106,
    ),
    "lettuce": dict(
        shape="box",
        half_size=(0.025, 0.02, 0.002),
        density=250.0,
        friction=0.2909,
        pen_pressure=1.053e06,
        shaft_shear=357.1,
        bearing=6.134e04,
        support=0.1778,
        damage_len=0.008428,
        strength_spread=0.9418,
    ),
    "pineapple": dict(
        shape="box",
        half_size=(0.016, 0.012, 0.01),
        density=1000.0,
        friction=0.7641,
        pen_pressure=1.939e07,
        shaft_shear=4949.0,
        bearing=3.112e04,
        support=0.1921,
        damage_len=0.07689,
    ),
    "spinach": dict(
        shape="box",
        half_size=(0.02, 0.015, 0.0015),
        density=250.0,
        friction=0.9246,
        pen_pressure=7.023e04,
        shaft_shear=22.87,
        bearing=7.458e04,
        support=0.2836,
        damage_len=0.006159,
    ),
    "strawberry": dict(
        shape="ellipsoid",
        half_size=(0.015, 0.013, 0.013),
        density=900.0,
        friction=0.3647,
        pen_pressure=3.108e05,
        shaft_shear=5082.0,
        bearing=9.239e05,
        support=1.612,
        damage_len=0.07986,
    ),
    # the paper's robot experiment (not in the real outcome file)
    "banana_unripe": dict(
        shape="ellipsoid",
        half_size=(0.016, 0.015, 0.008),
        density=980.0,
        friction=0.45,
        pen_pressure=5.00e05,
        shaft_shear=420.0,
        bearing=5.00e04,
        support=1.5,
        damage_len=0.008,
    ),
    "banana_ripe": dict(
        shape="ellipsoid",
        half_size=(0.016, 0.015, 0.008),
        density=940.0,
        friction=1.13,
        pen_pressure=6.138e04,
        shaft_shear=177.3,
        bearing=3.021e04,
        support=1.602,
        damage_len=0.007414,
    ),
}


def get_config(variant: str | None = None) -> config_dict.ConfigDict:
    """The library as a ConfigDict: one sub-dict per food (module docstring)."""
    if variant not in FITS:
        raise ValueError(f"unknown library {variant!r}; expected one of {list(FITS)}")
    entries = {name: dict(entry) for name, entry in FOODS.items()}
    if FITS[variant] is not None:
        fit = json.loads((pathlib.Path(__file__).parent / FITS[variant]).read_text())
        for food, values in fit["foods"].items():
            entries[food].update({k: float(values[k]) for k in fit["params"]})
    return config_dict.ConfigDict(entries)
