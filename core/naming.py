"""Names shared by results, tables and figures: stations, ball columns, the target function.

Stations of the flexible shaft (paper 000): ``rs1``, ``rs2``.. the supports, ``rb1``.. the
balancers, ``rim1``.. the unbalance planes and ``rd1``.. the disks, in that order; each
name is also the column of that station's whirl radius (m) in every table.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

__all__ = [
    "STATION_KINDS",
    "TARGET_STATIONS",
    "ball_column",
    "station_names",
    "target_function_mm2",
]

#: Prefix of each kind of station and what it is.
STATION_KINDS = {"rs": "support", "rb": "balancer", "rim": "unbalance plane", "rd": "disk"}

#: The stations of paper 000's target function rs1² + rb1² + rim1².
TARGET_STATIONS = ("rs1", "rb1", "rim1")

#: Square millimetres per square metre.
MM2_PER_M2 = 1e6


def station_names(supports: int, balancers: int, unbalances: int, disks: int = 0) -> list[str]:
    """``rs1..``, ``rb1..``, ``rim1..``, ``rd1..`` for the given numbers of stations of
    each kind."""
    counts = dict(zip(STATION_KINDS, (supports, balancers, unbalances, disks), strict=True))
    return [f"{kind}{i + 1}" for kind, n in counts.items() for i in range(n)]


def ball_column(balancer: int, ball: int) -> str:
    """``phi11``, ``phi12``, ..: the column of ball ``ball`` of balancer ``balancer``
    (both counted from 0)."""
    return f"phi{balancer + 1}{ball + 1}"


def target_function_mm2(
    amplitudes: Mapping[str, float], stations: Sequence[str] = TARGET_STATIONS
) -> float:
    """Paper 000's target function rs1² + rb1² + rim1², mm², of station whirl radii (m);
    a station missing from ``amplitudes`` counts 0."""
    return MM2_PER_M2 * sum(float(amplitudes.get(k, 0.0)) ** 2 for k in stations)
