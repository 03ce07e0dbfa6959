"""Write a calibration fit (scripts/calibrate.py's OUT json) into configs/foods.py.

Only the fitted physical parameters of the foods in the fit change; every other
line of configs/foods.py stays as it is. The file is rewritten atomically.

    PYTHONPATH=. python scripts/apply_fit.py calib/foods_fit.json
"""

from __future__ import annotations

import argparse
import json
import pathlib
import re
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from mjx_bite.io import atomic_write_text  # noqa: E402

FOODS_FILE = pathlib.Path(__file__).resolve().parents[1] / "configs/foods.py"
# what a fit json without a "params" list (older calibrate.py runs) fitted
FITTED = ("pen_pressure", "shaft_shear", "bearing", "support", "damage_len", "friction")
# FoodSpec fields with a default: an entry may omit them, a fit then adds them
OPTIONAL = ("strength_spread", "size_spread")


def _number(v: float) -> str:
    """4 significant digits, in the file's style (2.00e06, 430.0)."""
    if abs(v) >= 1e4:
        mantissa, exponent = f"{v:.3e}".split("e")
        return f"{mantissa}e{int(exponent):02d}"
    return repr(float(f"{v:.4g}"))


def apply_fit(
    text: str, fit: dict[str, dict[str, float]], params: tuple[str, ...] = FITTED
) -> str:
    """configs/foods.py source with the fitted values of `fit` substituted.

    Only the fields in params change; an OPTIONAL field missing from an
    entry is added as its last line.
    """
    for food, values in fit.items():
        start = re.search(rf'^    "{re.escape(food)}": dict\(\n', text, re.M)
        if start is None:
            raise ValueError(f"{food!r} has no entry in configs/foods.py")
        end = text.index("\n    ),\n", start.end())
        block = text[start.end() : end]
        for name in params:
            block, n = re.subn(
                rf"^(\s+{name}=)[^,\n]+,",
                lambda m, v=values[name]: f"{m.group(1)}{_number(v)},",
                block,
                flags=re.M,
            )
            if n == 0 and name in OPTIONAL:
                block, n = f"{block}\n        {name}={_number(values[name])},", 1
            if n != 1:
                raise ValueError(f"{food}: expected one {name}= line, found {n}")
        text = text[: start.end()] + block + text[end:]
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("fit", type=pathlib.Path)
    ap.add_argument("--foods-file", type=pathlib.Path, default=FOODS_FILE)
    args = ap.parse_args()
    saved = json.loads(args.fit.read_text())
    fit = saved["foods"]
    params = tuple(saved.get("params", FITTED))
    text = apply_fit(args.foods_file.read_text(), fit, params)
    atomic_write_text(args.foods_file, text)
    print(f"wrote {len(fit)} fitted foods into {args.foods_file}")


if __name__ == "__main__":
    main()
