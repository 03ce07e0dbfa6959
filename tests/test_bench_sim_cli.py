"""scripts/bench_sim.py refuses a CPU batch that would stall, before compiling."""

import os
import subprocess
import sys


def test_cpu_batch_past_the_cap_is_an_error(tmp_path):
    out = tmp_path / "bench.md"
    env = dict(os.environ, PYTHONPATH=".", JAX_PLATFORMS="cpu")
    proc = subprocess.run(
        [sys.executable, "scripts/bench_sim.py", "--modes", "fork",
         "--batch", "64,8192", "--out", str(out)],
        capture_output=True, text=True, env=env,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "--batch 8192 on a CPU" in proc.stderr and "<= 256" in proc.stderr
    assert not out.exists()  # refused before the batch-64 row was timed


def test_a_bad_wait_stride_is_an_error_before_any_compile(tmp_path):
    out = tmp_path / "bench.md"
    env = dict(os.environ, PYTHONPATH=".", JAX_PLATFORMS="cpu")
    for bad, says in (("2,0", "wait_stride=0"), ("2,x", "invalid literal")):
        proc = subprocess.run(
            [sys.executable, "scripts/bench_sim.py", "--modes", "",
             "--stride-study", bad, "--out", str(out)],
            capture_output=True, text=True, env=env,
        )  # fmt: skip
        assert proc.returncode == 2, proc.stderr
        assert "--stride-study" in proc.stderr and says in proc.stderr
        assert not out.exists()
