"""Food library: physical parameters of every food (hand-set until calibrated).

Each entry is physical parameters only (see mjx_bite/sim/foods.py FoodSpec):
shape class, nominal half-sizes in m (axis 0 = major axis), density kg/m^3,
item-plate friction, and the tine-food model's strengths: tip cutting
pressure pen_pressure (Pa), shaft shear (holding) stress shaft_shear (Pa),
lateral bearing pressure bearing (Pa), support coefficient (axial holding per
unit lateral load on the tines, the wrap-around friction of soft flesh), and
damage_len (m of lateral tine travel through the flesh that destroys the
grip). Per instance, half-sizes vary uniformly by +-size_spread and the
strengths log-normally with sigma strength_spread.

STATUS: hand-set, physically sensible values, not yet calibrated: bite-sized
pieces; cutting pressures of 1-6 MPa (1-5 N per tine) for firm items and
0.15-0.8 MPa for soft ones; wet cut surfaces with plate friction 0.3-0.6; the
shaft shear was set from the model's own holding threshold (the shear at which
the item's weight equals the shaft friction of the tines a vertical skewer
embeds, 165-920 Pa here), times 1.35 for the lift's peak acceleration
(measured: the VS holding threshold of a nominal strawberry lies between 300
and 390 Pa), times the log-normal factor that gives a VS success rate near the
real one: a physical order-of-magnitude choice, not a fit.
scripts/calibrate.py fits them on the GPU and prints the entries to paste here.
"""

from ml_collections import config_dict

FOODS = {
    "apple": dict(
        shape="box",
        half_size=(0.022, 0.0085, 0.01),
        density=840.0,
        friction=0.4,
        pen_pressure=2.00e06,
        shaft_shear=1130.0,
        bearing=3.00e05,
        support=1.0,
        damage_len=0.04,
    ),
    "banana": dict(
        shape="ellipsoid",
        half_size=(0.016, 0.015, 0.008),
        density=950.0,
        friction=0.35,
        pen_pressure=3.00e05,
        shaft_shear=340.0,
        bearing=3.00e04,
        support=2.0,
        damage_len=0.006,
    ),
    "bell_pepper": dict(
        shape="box",
        half_size=(0.02, 0.008, 0.003),
        density=600.0,
        friction=0.45,
        pen_pressure=2.50e06,
        shaft_shear=970.0,
        bearing=4.00e05,
        support=1.0,
        damage_len=0.04,
    ),
    "broccoli": dict(
        shape="ellipsoid",
        half_size=(0.018, 0.015, 0.014),
        density=380.0,
        friction=0.5,
        pen_pressure=8.00e05,
        shaft_shear=350.0,
        bearing=1.00e05,
        support=1.0,
        damage_len=0.03,
    ),
    "cantaloupe": dict(
        shape="box",
        half_size=(0.015, 0.013, 0.012),
        density=940.0,
        friction=0.35,
        pen_pressure=6.00e05,
        shaft_shear=1040.0,
        bearing=6.00e04,
        support=1.0,
        damage_len=0.03,
    ),
    "carrot": dict(
        shape="capsule",
        half_size=(0.025, 0.006, 0.006),
        density=1030.0,
        friction=0.4,
        pen_pressure=6.00e06,
        shaft_shear=430.0,
        bearing=6.00e05,
        support=0.8,
        damage_len=0.05,
    ),
    "cauliflower": dict(
        shape="ellipsoid",
        half_size=(0.017, 0.015, 0.013),
        density=450.0,
        friction=0.5,
        pen_pressure=1.00e06,
        shaft_shear=350.0,
        bearing=1.00e05,
        support=1.0,
        damage_len=0.03,
    ),
    "celery": dict(
        shape="box",
        half_size=(0.025, 0.007, 0.005),
        density=950.0,
        friction=0.4,
        pen_pressure=2.50e06,
        shaft_shear=1740.0,
        bearing=3.00e05,
        support=1.0,
        damage_len=0.04,
    ),
    "cherry_tomato": dict(
        shape="ellipsoid",
        half_size=(0.012, 0.012, 0.011),
        density=1000.0,
        friction=0.3,
        pen_pressure=8.00e05,
        shaft_shear=360.0,
        bearing=5.00e04,
        support=1.0,
        damage_len=0.02,
    ),
    "grape": dict(
        shape="ellipsoid",
        half_size=(0.011, 0.009, 0.009),
        density=1080.0,
        friction=0.3,
        pen_pressure=7.00e05,
        shaft_shear=420.0,
        bearing=6.00e04,
        support=1.0,
        damage_len=0.02,
    ),
    "honeydew": dict(
        shape="box",
        half_size=(0.015, 0.013, 0.012),
        density=950.0,
        friction=0.35,
        pen_pressure=7.00e05,
        shaft_shear=910.0,
        bearing=7.00e04,
        support=1.0,
        damage_len=0.03,
    ),
    "kale": dict(
        shape="box",
        half_size=(0.025, 0.02, 0.003),
        density=300.0,
        friction=0.6,
        pen_pressure=5.00e05,
        shaft_shear=470.0,
        bearing=3.00e04,
        support=0.5,
        damage_len=0.02,
    ),
    "kiwi": dict(
        shape="ellipsoid",
        half_size=(0.016, 0.014, 0.008),
        density=1040.0,
        friction=0.35,
        pen_pressure=4.00e05,
        shaft_shear=490.0,
        bearing=4.00e04,
        support=1.0,
        damage_len=0.02,
    ),
    "lettuce": dict(
        shape="box",
        half_size=(0.025, 0.02, 0.002),
        density=250.0,
        friction=0.6,
        pen_pressure=3.00e05,
        shaft_shear=620.0,
        bearing=2.00e04,
        support=0.5,
        damage_len=0.02,
    ),
    "pineapple": dict(
        shape="box",
        half_size=(0.016, 0.012, 0.01),
        density=1000.0,
        friction=0.4,
        pen_pressure=1.20e06,
        shaft_shear=1260.0,
        bearing=2.00e05,
        support=1.0,
        damage_len=0.04,
    ),
    "spinach": dict(
        shape="box",
        half_size=(0.02, 0.015, 0.0015),
        density=250.0,
        friction=0.6,
        pen_pressure=2.00e05,
        shaft_shear=330.0,
        bearing=1.50e04,
        support=0.5,
        damage_len=0.02,
    ),
    "strawberry": dict(
        shape="ellipsoid",
        half_size=(0.015, 0.013, 0.013),
        density=900.0,
        friction=0.4,
        pen_pressure=5.00e05,
        shaft_shear=530.0,
        bearing=5.00e04,
        support=1.0,
        damage_len=0.03,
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
        friction=0.6,
        pen_pressure=1.50e05,
        shaft_shear=190.0,
        bearing=1.50e04,
        support=2.5,
        damage_len=0.004,
    ),
}


def get_config() -> config_dict.ConfigDict:
    """The library as a ConfigDict: one sub-dict per food."""
    return config_dict.ConfigDict({name: dict(entry) for name, entry in FOODS.items()})
