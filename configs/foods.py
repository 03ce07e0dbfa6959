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

STATUS: hand-set, physically sensible values (bite-sized pieces; firm items
have cutting pressures of 1-6 MPa, i.e. 1-5 N per tine, soft ones 0.1-0.5 MPa),
not yet calibrated. scripts/calibrate.py fits them on the GPU and prints the
entries to paste here.
"""

from ml_collections import config_dict

FOODS = {
    "apple": dict(shape="box", half_size=(0.020, 0.012, 0.010), density=840.0,
                  friction=0.5, pen_pressure=2.0e6, shaft_shear=3.0e3, bearing=3.0e5,
                  support=1.0, damage_len=0.02),
    "banana": dict(shape="ellipsoid", half_size=(0.016, 0.015, 0.008), density=950.0,
                   friction=0.6, pen_pressure=3.0e5, shaft_shear=600.0, bearing=3.0e4,
                   support=2.0, damage_len=0.004),
    "bell_pepper": dict(shape="box", half_size=(0.020, 0.008, 0.003), density=600.0,
                        friction=0.5, pen_pressure=2.5e6, shaft_shear=4.0e3,
                        bearing=4.0e5, support=1.0, damage_len=0.02),
    "broccoli": dict(shape="ellipsoid", half_size=(0.018, 0.015, 0.014), density=380.0,
                     friction=0.7, pen_pressure=8.0e5, shaft_shear=2.0e3,
                     bearing=1.0e5, support=1.0, damage_len=0.01),
    "cantaloupe": dict(shape="box", half_size=(0.015, 0.013, 0.012), density=940.0,
                       friction=0.5, pen_pressure=6.0e5, shaft_shear=1.5e3,
                       bearing=6.0e4, support=1.2, damage_len=0.008),
    "carrot": dict(shape="capsule", half_size=(0.025, 0.006, 0.006), density=1030.0,
                   friction=0.5, pen_pressure=6.0e6, shaft_shear=2.0e3, bearing=6.0e5,
                   support=0.8, damage_len=0.03),
    "cauliflower": dict(shape="ellipsoid", half_size=(0.017, 0.015, 0.013),
                        density=450.0, friction=0.7, pen_pressure=1.0e6,
                        shaft_shear=2.0e3, bearing=1.0e5, support=1.0, damage_len=0.01),
    "celery": dict(shape="box", half_size=(0.025, 0.007, 0.005), density=950.0,
                   friction=0.5, pen_pressure=2.5e6, shaft_shear=4.0e3, bearing=3.0e5,
                   support=1.0, damage_len=0.02),
    "cherry_tomato": dict(shape="ellipsoid", half_size=(0.012, 0.012, 0.011),
                          density=1000.0, friction=0.3, pen_pressure=8.0e5,
                          shaft_shear=1.5e3, bearing=5.0e4, support=1.0,
                          damage_len=0.006),
    "grape": dict(shape="ellipsoid", half_size=(0.011, 0.009, 0.009), density=1080.0,
                  friction=0.3, pen_pressure=7.0e5, shaft_shear=2.0e3, bearing=6.0e4,
                  support=1.0, damage_len=0.006),
    "honeydew": dict(shape="box", half_size=(0.015, 0.013, 0.012), density=950.0,
                     friction=0.5, pen_pressure=7.0e5, shaft_shear=1.8e3,
                     bearing=7.0e4, support=1.2, damage_len=0.008),
    "kale": dict(shape="box", half_size=(0.025, 0.020, 0.003), density=300.0,
                 friction=0.8, pen_pressure=5.0e5, shaft_shear=400.0, bearing=3.0e4,
                 support=0.5, damage_len=0.005),
    "kiwi": dict(shape="ellipsoid", half_size=(0.016, 0.014, 0.008), density=1040.0,
                 friction=0.5, pen_pressure=4.0e5, shaft_shear=1.0e3, bearing=4.0e4,
                 support=1.2, damage_len=0.006),
    "lettuce": dict(shape="box", half_size=(0.025, 0.020, 0.002), density=250.0,
                    friction=0.8, pen_pressure=3.0e5, shaft_shear=400.0, bearing=2.0e4,
                    support=0.5, damage_len=0.005),
    "pineapple": dict(shape="box", half_size=(0.016, 0.012, 0.010), density=1000.0,
                      friction=0.6, pen_pressure=1.2e6, shaft_shear=4.0e3,
                      bearing=2.0e5, support=1.0, damage_len=0.02),
    "spinach": dict(shape="box", half_size=(0.020, 0.015, 0.0015), density=250.0,
                    friction=0.8, pen_pressure=2.0e5, shaft_shear=300.0,
                    bearing=1.5e4, support=0.5, damage_len=0.004),
    "strawberry": dict(shape="ellipsoid", half_size=(0.015, 0.013, 0.013),
                       density=900.0, friction=0.5, pen_pressure=5.0e5,
                       shaft_shear=2.0e3, bearing=5.0e4, support=1.2,
                       damage_len=0.008),
    # the paper's robot experiment (not in the real outcome file)
    "banana_unripe": dict(shape="ellipsoid", half_size=(0.016, 0.015, 0.008),
                          density=980.0, friction=0.6, pen_pressure=5.0e5,
                          shaft_shear=900.0, bearing=5.0e4, support=1.5,
                          damage_len=0.005),
    "banana_ripe": dict(shape="ellipsoid", half_size=(0.016, 0.015, 0.008),
                        density=940.0, friction=0.6, pen_pressure=1.5e5,
                        shaft_shear=200.0, bearing=1.5e4, support=2.5,
                        damage_len=0.002),
}


def get_config() -> config_dict.ConfigDict:
    """The library as a ConfigDict: one sub-dict per food."""
    return config_dict.ConfigDict({name: dict(entry) for name, entry in FOODS.items()})
