"""Food library: physical parameters of every food (see STATUS below).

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

STATUS: partly calibrated. The fitted values of 15 foods come from a CPU run of
scripts/calibrate.py (39 generations: 26 at population 8 with 1 instance per
cell, 13 at population 8 with 2 instances, search means), written here by
scripts/apply_fit.py. Each fit was kept only where it lowered the
per-background MAE against the real table on independent instances (the default
8-instance table): it did for 15 of 17 foods (e.g. carrot 0.43 -> 0.15, spinach
0.60 -> 0.20). banana_ripe comes from a CPU run fitted to the paper's robot
figures alone (`--foods banana_unripe,banana_ripe`, 20 generations at
population 8 with 8 instances): on 64 independent plate attempts per action
its VS/TV/TA success went from 0.02/0.00/0.31 (hand-set) to 0.00/0.16/0.84
(paper 0/0/0.83). The same run made banana_unripe worse (TV 0.14 -> 0.06 against
0.27), so it was not kept. banana_unripe keeps its hand-set values: physically
sensible starting points (cutting pressures of 1-6 MPa for firm items, 0.15-0.8
MPa for soft ones; wet-surface plate friction 0.3-0.6; shaft shear set from the
model's own VS holding threshold), not fits.
banana (the real-data food) was refitted after revision 4 on CPU (`--foods
banana`, 17 generations at population 8 with 8 instances): on 24 independent
instances per cell its per-background MAE went from 0.256 to 0.161 (TA isolated
/ lettuce / wall 0.00 / 0.00 / 0.29 -> 0.25 / 0.29 / 0.54; robot 0.2 / 0.6 / 0.9).
carrot was refitted the same way (13 generations): at 64 x 4 on the GPU, before,
it was almost never skewered (VS90 0.03 against the robot's 0.53); on 24
independent instances per cell its per-background MAE went from 0.162 to 0.125
(VS90 0.03 -> 0.35; TV90 stays 0.00 against 0.43). The fit raised its plate
friction to 0.92, above the 0.3-0.6 of a wet plate: read it as an effective
parameter, not a measured one.
grape and honeydew were refitted after revision 4 on CPU (`--foods
bell_pepper,grape,kiwi,honeydew,apple,celery`, 15 generations at population 8
with 4 instances; honeydew's values were hand-set before). On 24 independent
instances per cell (`--config.seed=11`) their per-background MAE went from 0.367
and 0.288 to 0.315 and 0.249. The run's other four fits were not kept: apple
(0.263 -> 0.275) and celery (0.273 -> 0.283) got worse, and bell_pepper (0.340 ->
0.306) and kiwi (0.277 -> 0.267) lost their best-pitch agreement with the robot
(both fits put TA level with or above VS and TV). Over the six foods the
per-background MAE went from 0.303 to 0.287; simulated isolated TA success still
exceeds the robot's by 0.48 on average (0.54 before); best pitch stays right for 2 of 6.
cherry_tomato, pineapple and spinach were refitted the same way (`--foods
kale,spinach,cherry_tomato,pineapple`, 8 generations at population 8 with 4
instances). On 24 independent instances per cell their per-background MAE went
from 0.231 / 0.232 / 0.194 to 0.214 / 0.140 / 0.189, best pitch unchanged
(pineapple TV0, pooled over backgrounds: 0.19 -> 0.75, robot 0.90); kale's fit
was worse (0.224 -> 0.229) and is not kept.
broccoli, cantaloupe, lettuce and strawberry were refitted the same way (11
generations): per-background MAE on 24 independent instances per cell 0.220 /
0.202 / 0.294 / 0.229 -> 0.205 / 0.165 / 0.290 / 0.224, best pitch right for all
four before and after (the lettuce and strawberry gains are within noise).
apple, bell_pepper, cauliflower, celery and kiwi were refitted the same way
(`--foods apple,celery,bell_pepper,kale,kiwi,cauliflower`, 13 generations at
population 8 with 6 instances): per-background MAE on 24 independent instances
per cell 0.302 / 0.356 / 0.208 / 0.280 / 0.345 -> 0.265 / 0.339 / 0.202 / 0.251
/ 0.318; bell_pepper's best pitch became right (VS), the others' did not change
(apple and celery stay wrong: simulated TA still beats VS). Apple's fitted
plate friction, 0.83, is an effective parameter, like carrot's. kale's fit was
worse again (0.233 -> 0.238) and is not kept; celery is no longer hand-set.
Before model revision 5 (below), this library at the fidelity scale (64
instances x 4 seeds per cell, 87,552
rollouts, 0 NaN; `mjx-bite simulate --config.num_instances=64
--config.num_seeds=4`, then scripts/sim_report.py): pooled MAE 0.174 (target
0.10), per-background MAE 0.226, best pitch right for 11 of 16 (apple, celery,
grape, honeydew and spinach wrong), banana TA isolated / wall 0.30 / 0.49,
banana_ripe VS / TV / TA 0.04 / 0.11 / 0.82, banana_unripe 0.54 / 0.20 / 0.46
(paper 0.33 / 0.27 / 0.30).
Model revision 5 made the insertion depth support-limited: the fork pushes at least
8 mm below the item's top unless the support stops it, and a lettuce leaf lets
the tips 4 mm into it, so thin items on a leaf are pierced through while the
plate pins them (robot: kale VS 0 isolated, 0.7 on lettuce). bell_pepper, kale
and lettuce were refitted after it on CPU (`--foods
kale,spinach,lettuce,bell_pepper`, 14 generations at population 8 with 4
instances): per-background MAE on the default table (8 independent instances
per cell) 0.347 / 0.219 / 0.286 -> 0.296 / 0.178 / 0.278. spinach's fit was
worse (0.189 -> 0.236: it learned to hold on the leaf, but also at TA and by
the rim) and is not kept. Over all foods the default table's pooled MAE went
from 0.172 (revision 4) to 0.168, the per-background MAE from 0.234 to 0.229.
At the fidelity scale (64 x 4, 87,552 rollouts, 0 NaN; 43.5 min on the 2-core
CPU) this library gives: pooled MAE 0.166, per-background MAE 0.219, best
pitch right for 11 of 16 (apple, grape, honeydew, lettuce and spinach wrong),
banana TA isolated / wall 0.30 / 0.49, banana_ripe VS / TV / TA 0.04 / 0.11 /
0.82, banana_unripe 0.54 / 0.20 / 0.46 (paper 0.33 / 0.27 / 0.30).
Model revision 6 changed no outcome (successes and summary features are bitwise
those of revision 5), so these figures hold for it.
grape and lettuce were refitted after it on CPU (`--foods apple,grape,lettuce
--population 8 --instances 4 --generations 14 --seed 7`), from a start with 3x
(grape) and 5x (lettuce) the cutting pressure and 0.6x the plate friction: a
probe had shown that a harder tip makes tilted-angled insertion push these items
across the plate, as on the robot, a basin the search from the old values did
not reach. On 24 independent instances x 2 seeds per cell (key 11) their
per-background MAE went from 0.304 / 0.218 to 0.282 / 0.204 (pooled 0.252 /
0.190 -> 0.215 / 0.188); apple's fit (0.261 -> 0.255 per background, but
0.152 -> 0.204 pooled) is not kept. The fitted plate frictions, 0.15 (grape)
and 0.29 (lettuce), are those of a wet skin and a wet leaf. At the fidelity
scale (64 x 4, 0 NaN; 30 min on the 2-core CPU) the library then gave: pooled
MAE 0.162, per-background MAE 0.214, best pitch right for 11 of 16 (the same
five wrong: grape's simulated VS90 0.87 now beats its TV90 0.66, robot 0.77 /
0.87), banana and both banana_* figures unchanged.
grape and honeydew were refitted again on CPU (`--foods
spinach,honeydew,strawberry,cherry_tomato,kiwi,bell_pepper,celery,grape
--population 8 --instances 4 --seeds 2 --generations 10 --sigma 0.3 --seed 8`,
42 min). On 24 independent instances x 2 seeds per cell (key 11) their
per-background MAE went from 0.283 / 0.238 to 0.271 / 0.203 (pooled 0.222 /
0.231 -> 0.173 / 0.124; honeydew's TA0 0.68 -> 0.42, robot 0.30). The other six
fits are not kept: strawberry, bell_pepper, celery and spinach got worse;
cherry_tomato's gain (0.195 -> 0.191) is below the up to 0.018 by which two
draws of the same values differ; kiwi's (0.318 -> 0.300 per background, 0.237
-> 0.093 pooled) puts its TA (0.56) above its TV (0.54), while the robot's TA
is the worst pitch (0.40 against 0.57), so its best pitch would turn wrong.
At the fidelity scale (64 x 4, 87,552 rollouts, 0 NaN; 34 min on the 2-core
CPU) the library then gave: pooled MAE 0.153, per-background MAE 0.212, best
pitch right for 11 of 16 (the same five wrong: honeydew's VS stays at 1.00
against the robot's 0.77), banana and both banana_* figures unchanged.
strength_spread (how much the strengths vary between instances) became a
fitted parameter. A search over it alone (`--foods
strawberry,broccoli,kale,lettuce,kiwi,cauliflower,pineapple,cantaloupe
--params strength_spread --population 6 --instances 4 --seeds 2 --generations
6 --sigma 0.5 --seed 9`, 19 min on CPU) is kept for lettuce only: on 24
independent instances x 2 seeds per cell (key 11) its per-background MAE went
from 0.156 to 0.137 at spread 0.94, and from 0.173 to 0.155 in a second draw
in which both values met the same execution noise. The other seven fits, and
spreads of 0.8 and 1.2 for all of them, gained less than 0.02 or got worse
(cauliflower 0.200 -> 0.236 at 0.8, pineapple 0.130 -> 0.169); with shared
noise, strawberry, broccoli and kiwi gain at most 0.012 at 1.2. A wider
spread pulls saturated rates (VS 1.00 for the melons, strawberry and
broccoli) off 1 only by also lowering the pitches that already match. At the
fidelity scale (64 x 4, 87,552 rollouts, 0 NaN; 31 min on the 2-core CPU)
the library now gives: pooled MAE 0.152, per-background MAE 0.211, best
pitch right for 11 of 16 (lettuce's TA, 0.40, still beats its VS, 0.38;
robot 0.30 / 0.60), banana and both banana_* figures unchanged.
The GPU run (population 16, 8 instances per cell) is still to come. banana_ripe's
fit predates model revision 4, which moved the `wall` background's
rim to the item's side away from the plate's centre (before, it stood wherever
the tilt pushed); on the default table that lowered simulated TA at the wall
from 0.74 to 0.55 (robot: 0.38) and the per-background MAE from 0.262 to 0.252.
scripts/calibrate.py fits it; scripts/apply_fit.py writes a fit in here.
"""

from ml_collections import config_dict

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


def get_config() -> config_dict.ConfigDict:
    """The library as a ConfigDict: one sub-dict per food."""
    return config_dict.ConfigDict({name: dict(entry) for name, entry in FOODS.items()})
