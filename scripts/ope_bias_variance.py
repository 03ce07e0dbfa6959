"""Bias and variance of DM, IPS and DR (policy value and imputed loss vectors) vs n.

Runs `mjx_bite.ope_study` on a synthetic ground truth or, with --outcomes, on an
outcome-table npz (arrays success [N, K, S], valid [N, K, S], food [N]). Writes
ope_bias_variance.{csv,md,png}, config.json and provenance.json to --out.

  PYTHONPATH=. python scripts/ope_bias_variance.py --out /tmp/ope --num-reps 1000
"""

import argparse
import pathlib

from mjx_bite.io import enable_compilation_cache  # noqa: E402

enable_compilation_cache()  # <cache root>/jax, as the CLI

import pandas as pd  # noqa: E402

from mjx_bite import io as mio  # noqa: E402
from mjx_bite import ope_study  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, required=True)
    parser.add_argument("--sizes", default="100,300,1000,3000,10000")
    parser.add_argument("--num-reps", type=int, default=1000)
    parser.add_argument("--chunk", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--outcomes", type=pathlib.Path, default=None)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    if args.outcomes is None:
        mean_loss, food = ope_study.synthetic_truth(args.seed)
    else:
        mean_loss, food = ope_study.outcome_truth(args.outcomes)
    df = ope_study.run_study(
        mean_loss, food, sizes, args.num_reps, args.seed, args.out, args.chunk
    )
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(df.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    mio.write_provenance(args.out, {k: str(v) for k, v in vars(args).items()})
    print(f"wrote {args.out}/ope_bias_variance.{{csv,md,png}}")


if __name__ == "__main__":
    main()
