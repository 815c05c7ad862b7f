"""Our Campbell diagram and unbalance response of a ROSS rotor against ROSS's own.

    python benchmarks/ross_comparison.py [--speeds 100] [--response-speeds 200] [--repeat 3]

ROSS's example rotor (``ross.rotor_example``: six Timoshenko elements, two disks, two
bearings; its bearings made isotropic, kyy = kxx = 1e6 N/m, with 500 N s/m of damping),
imported by :func:`autobalancer.shaft.ross.from_ross`. Both codes in the same run (shared
machines: only the ratios count), each timed as the best of ``--repeat`` after one warm-up
(numba's kernels and ROSS's caches loaded):

* the Campbell diagram at ``--speeds`` speeds, 8 modes: ours (``campbell``) against
  ``Rotor.run_campbell``;
* the unbalance response at ``--response-speeds`` speeds: ours (``unbalance_response``)
  against ``Rotor.run_unbalance_response``.

Targets (issue 15): both faster than ROSS (ratio ROSS / ours above 1). The largest relative
difference of the frequencies and amplitudes is printed beside each (tests/test_ross.py
asserts them).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from autobalancer.shaft.campbell_diagram import campbell
from autobalancer.shaft.forced_response import unbalance_response
from autobalancer.shaft.ross import from_ross, import_ross


def _best(run: Callable[[], object], repeat: int) -> tuple[float, object]:
    """The least wall time (s) of ``repeat`` runs after a warm-up, and the last result."""
    result = run()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - start)
    return min(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=int, default=100)
    parser.add_argument("--response-speeds", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rs = import_ross()
    example = rs.rotor_example()
    bearings = [rs.BearingElement(n=b.n, kxx=1e6, cxx=500.0) for b in example.bearing_elements]
    rotor = rs.Rotor(example.shaft_elements, example.disk_elements, bearings)
    params = from_ross(rotor)

    speeds = np.linspace(10.0, 1500.0, args.speeds)
    ours_time, ours = _best(lambda: campbell(params, speeds, modes=8), args.repeat)
    ross_time, ross = _best(lambda: rotor.run_campbell(speeds, frequencies=12), args.repeat)
    wd = np.asarray(ross.wd)
    gap = max(np.min(np.abs(wd[k] - f)) / f for k in range(speeds.size) for f in ours.frequency[k])
    print(
        f"campbell, {speeds.size} speeds: ours {ours_time:.3f} s, ROSS {ross_time:.3f} s, "
        f"ratio {ross_time / ours_time:.1f} (largest frequency difference {gap:.1e})"
    )

    speeds = np.linspace(10.0, 1500.0, args.response_speeds)
    node, unbalance = 2, 1e-6  # kg m, at the first disk; ours a 0.1 g point mass
    unbalanced = from_ross(
        rotor, unbalances=1, unbalance_z=0.5, unbalance_mass=1e-4, unbalance_eccentricity=1e-2
    )
    ours_time, ours = _best(lambda: unbalance_response(unbalanced, speeds), args.repeat)
    ross_time, ross = _best(
        lambda: rotor.run_unbalance_response(node, unbalance, 0.0, frequency=speeds),
        args.repeat,
    )
    x = np.abs(np.asarray(ross.forced_resp)[6 * node])
    gap = np.max(np.abs(ours.amplitude[:, list(ours.stations).index("rd1")] / x - 1))
    print(
        f"unbalance response, {speeds.size} speeds: ours {ours_time:.3f} s, "
        f"ROSS {ross_time:.3f} s, ratio {ross_time / ours_time:.1f} "
        f"(largest amplitude difference {gap:.1e})"
    )


if __name__ == "__main__":
    main()
