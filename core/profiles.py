"""Drive-speed profiles Ω(t): constant, ramp, or a piecewise-linear start-up schedule."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autobalancer.errors import ParameterError

__all__ = ["SpeedProfile"]


@dataclass(frozen=True)
class SpeedProfile:
    """Piecewise-linear drive speed through the knots ``(times[k], speeds[k])``.

    Before the first knot and after the last one the speed is constant. Times in s,
    speeds in rad/s.
    """

    times: tuple[float, ...]
    speeds: tuple[float, ...]

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        w = np.asarray(self.speeds, dtype=float)
        if t.size == 0 or t.shape != w.shape:
            raise ParameterError("a speed profile needs as many times as speeds (at least one)")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(w))):
            raise ParameterError("speed profile times and speeds must be finite")
        if np.any(np.diff(t) <= 0):
            raise ParameterError("speed profile times must increase strictly")
        if np.any(w < 0):
            raise ParameterError("speed profile speeds must be >= 0 rad/s")

    @classmethod
    def constant(cls, omega: float) -> SpeedProfile:
        return cls((0.0,), (float(omega),))

    @classmethod
    def ramp(cls, omega_start: float, omega_end: float, duration: float) -> SpeedProfile:
        """Linear change from ``omega_start`` to ``omega_end`` over ``duration`` s."""
        if not duration > 0:
            raise ParameterError(f"ramp duration must be > 0 s (got {duration!r})")
        return cls((0.0, float(duration)), (float(omega_start), float(omega_end)))

    @classmethod
    def staged(
        cls,
        omega_settle: float,
        omega_final: float,
        *,
        spin_up: float,
        dwell: float,
        final_ramp: float,
    ) -> SpeedProfile:
        """The start-up of paper 001, Sec. 7: up to just above resonance, dwell, then slowly up.

        From rest to ``omega_settle`` in ``spin_up`` s, held for ``dwell`` s so the balls
        settle where the equilibrium set is small, then to ``omega_final`` in ``final_ramp`` s.
        """
        for name, value in (("spin_up", spin_up), ("dwell", dwell), ("final_ramp", final_ramp)):
            if not value > 0:
                raise ParameterError(f"staged profile {name} must be > 0 s (got {value!r})")
        t1 = float(spin_up)
        t2 = t1 + float(dwell)
        t3 = t2 + float(final_ramp)
        return cls(
            (0.0, t1, t2, t3), (0.0, float(omega_settle), float(omega_settle), float(omega_final))
        )

    def omega(self, t: float) -> float:
        """Ω(t), rad/s."""
        return float(np.interp(t, self.times, self.speeds))

    def domega(self, t: float) -> float:
        """dΩ/dt at t, rad/s^2 (the slope of the segment containing t; 0 outside)."""
        times = self.times
        if len(times) == 1 or t < times[0] or t >= times[-1]:
            return 0.0
        k = int(np.searchsorted(times, t, side="right")) - 1
        return (self.speeds[k + 1] - self.speeds[k]) / (times[k + 1] - times[k])

    @property
    def end(self) -> float:
        """Time of the last knot, s."""
        return self.times[-1]
