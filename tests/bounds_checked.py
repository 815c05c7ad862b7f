"""Run a script of compiled code with numba's bounds checking on, in a fresh process."""

import os
import subprocess
import sys
from pathlib import Path


def run_bounds_checked(script: str, cache: Path) -> None:
    """Run ``script`` (Python source that prints ``ok`` at its end) in a fresh process with
    numba's bounds checking on and its own kernel cache ``cache``; fail with its stderr.

    numba does not check indices unless asked. NUMBA_OPT=0: LLVM does not optimise (the
    compilation, nearly all of such a run, takes 45 s instead of 65 s); the bounds checks
    are numba's own code, emitted before LLVM sees the function, so the same accesses are
    checked either way.
    """
    env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_OPT="0", NUMBA_CACHE_DIR=str(cache))
    run = subprocess.run(
        [sys.executable, "-c", script],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        cwd=Path(__file__).parents[1],
    )
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr[-2000:]
