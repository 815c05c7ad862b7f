"""Speed of the flexible-shaft equilibria and stability sweeps, against the solver before
issue 12 (commit 13bb17c, loaded from git) in the same run.

    python benchmarks/equilibria.py

Targets (issue 12): ``equilibria`` of either preset-scale rotor or of the issue's
laboratory rig under 0.3 s, of a three-balancer rotor under 1 s; a 200-speed
``stability`` sweep under 0.2 s. Each time is the best of three in this process.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from autobalancer.errors import AutobalancerError
from autobalancer.presets import load
from autobalancer.shaft import branch as current_branch
from autobalancer.shaft import equilibria as current
from autobalancer.shaft.linearisation import eigenvalues, linearise
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams

BASELINE = "13bb17c"
LAB_RIG = [
    "omega=350",
    "youngs_modulus=1e12",
    "shaft_length=0.4",
    "support_mass=0.8",
    "support_stiffness=8e4",
    "support_damping=15",
    "balancer_z=0.1,0.3",
    "balancer_mass=3",
    "balancer_radius=0.05",
    "balancer_eccentricity=0",
    "race_radius=0.04",
    "ball_mass=0.0015",
    "ball_damping=4e-6",
    "unbalances=2",
    "unbalance_z=0.2,0.35",
    "unbalance_mass=0.0004,0.0007",
    "unbalance_eccentricity=0.04,0.04",
    "unbalance_angle=0,2.0",
]


def baseline_solver():
    """core/shaft/equilibria.py of the baseline commit, imported as a module."""
    root = Path(__file__).resolve().parents[1]
    source = subprocess.run(
        ["git", "show", f"{BASELINE}:core/shaft/equilibria.py"],
        cwd=root,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    path = Path(tempfile.mkdtemp()) / "baseline_equilibria.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("baseline_equilibria", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (its dataclasses look their module up)
    spec.loader.exec_module(module)
    return module


def best(run: Callable[[], object], repeat: int = 3) -> tuple[float, str]:
    """Best wall time of ``repeat`` runs (s) and what the run gave (or its error)."""
    times, outcome = [], ""
    for _ in range(repeat):
        start = time.perf_counter()
        try:
            outcome = str(run())
        except AutobalancerError as exc:
            outcome = f"fails: {exc}"
        times.append(time.perf_counter() - start)
    return min(times), outcome


def sweep_stages(params: ShaftParams, omegas: np.ndarray) -> str:
    """Best-of-three times of the current sweep's stages: following the balanced branch,
    linearising it (K, C, M) and the eigenvalues."""
    states = current_branch.balanced_branch(params, omegas)
    found = ~np.isnan(states[:, 0])
    model = ShaftModel(params)
    branch, _ = best(lambda: current_branch.balanced_branch(params, omegas))
    lin, _ = best(lambda: linearise(model, states[found], omegas[found]))
    K, C, M = linearise(model, states[found], omegas[found])
    eig, _ = best(lambda: eigenvalues(K, C, M))
    return f"branch {branch:.3f} s, linearise {lin:.3f} s, eigenvalues {eig:.3f} s"


def main() -> None:
    old = baseline_solver()
    preset = load("flexible-shaft").params
    rotors = {
        "preset (paper 000)": preset,
        "issue 12 laboratory rig": preset.with_assignments(LAB_RIG),
        "three balancers": preset.replace(
            balancers=3,
            balancer_z=(0.4, 1.0, 1.6),
            ball_mass=0.2,
            unbalances=2,
            unbalance_z=(0.7, 1.3),
            unbalance_mass=(0.3, 0.25),
            unbalance_angle=(0.0, 2.0),
        ),
    }
    # the former solver's grid has 8000 starts for three balancers: minutes, not run
    slow = {"three balancers"}
    targets = {"preset (paper 000)": 0.3, "issue 12 laboratory rig": 0.3}

    def summary(found) -> str:
        kinds = [(e.kind, e.stable) for e in found]
        return f"{len(found)} equilibria, {sum(s for _, s in kinds)} stable"

    current.equilibria(preset)  # compile and load the kernels
    for name, params in rotors.items():
        new, got = best(lambda p=params: summary(current.equilibria(p)))
        if name in slow:
            baseline = "baseline not run (minutes)"
        else:
            base, was = best(lambda p=params: summary(old.equilibria(p)), repeat=1)
            baseline = f"baseline {base:.2f} s ({was}); ratio {base / new:.0f}x"
        target = targets.get(name, 1.0)
        print(
            f"equilibria, {name}: {new:.3f} s ({got}); {baseline}; target < {target} s: "
            f"{'met' if new < target else 'MISSED'}",
            flush=True,
        )
    speeds = np.linspace(10.0, 330.0, 200)
    for name, params in (("preset", preset), ("laboratory rig", rotors["issue 12 laboratory rig"])):
        w = speeds * params.omega / preset.omega

        def found(sweep) -> str:
            if isinstance(sweep, dict):  # the baseline's sweep: lists, None where not found
                return f"found at {sum(g is not None for g in sweep['max_real_eigenvalue'])}"
            return f"found at {int(np.isfinite(sweep.max_real_eigenvalue).sum())}"

        new, got = best(lambda p=params, w=w: found(current_branch.stability_sweep(p, w)))
        base, was = best(lambda p=params, w=w: found(old.stability_sweep(p, w)), repeat=1)
        print(
            f"200-speed stability sweep, {name}: {new:.3f} s ({got}); baseline {base:.2f} s "
            f"({was}); ratio {base / new:.1f}x; target < 0.2 s: "
            f"{'met' if new < 0.2 else 'MISSED'}; of it: {sweep_stages(params, w)}",
            flush=True,
        )


if __name__ == "__main__":
    sys.exit(main())
