"""The shaft's own mass: what beam elements cost a time response, against the massless shaft.

    python benchmarks/shaft_mass.py [--t-end 20] [--repeat 2]

Target (issue 15): the 20 s response of the preset with a ten-element massive shaft under
2 s where the massless preset takes its documented 1.2 s, i.e. at most 1.67 times the
massless run's time, measured in the same run (these machines are shared: only the ratio
is compared). The massive rotors are the preset with a steel shaft (7850 kg/m³) of 2 and
3 elements per span (8 and 12 elements), at the default step.
"""

from __future__ import annotations

import argparse
import time

from autobalancer.presets import load
from autobalancer.shaft.response import simulate

#: Largest time of a ten-element massive shaft over the massless one (2 s / 1.2 s).
TARGET = 2.0 / 1.2


def best(params, t_end: float, repeat: int) -> float:
    """The fastest of ``repeat`` runs of ``t_end`` s, in s (after a short compiling run)."""
    simulate(params, 0.01)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        simulate(params, t_end)
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=20.0, help="simulated seconds (20)")
    parser.add_argument("--repeat", type=int, default=2, help="runs of each, best taken (2)")
    args = parser.parse_args()
    preset = load("flexible-shaft").params
    baseline = best(preset, args.t_end, args.repeat)
    print(f"massless preset, {args.t_end:g} s: {baseline:.2f} s (the baseline)")
    for per_span in (2, 3):
        massive = preset.replace(shaft_density=7850.0, shaft_elements=per_span)
        seconds = best(massive, args.t_end, args.repeat)
        ratio = seconds / baseline
        verdict = "met" if ratio <= TARGET else "NOT met"
        print(
            f"steel shaft, {4 * per_span} elements: {seconds:.2f} s, {ratio:.2f} x the "
            f"massless run (target <= {TARGET:.2f} x: {verdict})"
        )


if __name__ == "__main__":
    main()
