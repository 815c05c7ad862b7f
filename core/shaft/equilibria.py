r"""Equilibria of the flexible shaft in the rotating frame, linearisation and stability.

An equilibrium is a state at rest in the frame turning with the shaft:
:math:`R(q^*, 0, 0) = 0` (:meth:`ShaftModel.static_residual`). It is found by Newton's
method with the exact Jacobian (complex-step differentiation of the residual) and a
backtracking line search, from many starts: for every balancer the balls are spread
symmetrically about a direction, over a grid of directions and spreads, and the
deflections are first solved for those ball angles. Solutions are merged when equal up to
the order of identical balls in a balancer.

Linearised about an equilibrium, :math:`M\,\Delta\ddot q + C\,\Delta\dot q + K\,\Delta q = 0`
with :math:`K = \partial R/\partial q`, :math:`C = \partial R/\partial\dot q` and the mass
matrix :math:`M(q^*)`; the eigenvalues of the first-order form decide stability. Zero
eigenvalues belong to continua of equilibria (more balls than needed to balance): they
count as neutral, not unstable.

*Kinds.* An equilibrium is **balanced** when the balls work against the unbalance: in
every balancer they are spread (the resultant :math:`R_j = \sum_l e^{i\varphi_{jl}}` of the
ball directions is neither :math:`p` long, all balls together, nor below :math:`0.05p`, balls
cancelling each other) and point away from the total unbalance
(:math:`\mathrm{Re}(R_j \bar U) < 0`, :math:`U = \sum_t m_t l_t e^{i\gamma_t}`), or when the
whirl vanishes altogether (perfect balancing, possible when the unbalances lie in the
balancer planes). This is the family that the balanced state of the Jeffcott balancer
becomes; the others, with balls collinear with the whirl, are **unbalanced**. When the
unbalance exceeds what all balls together can cancel (:math:`|U| > \sum_j p\,m_j\rho_j`),
no equilibrium is balanced and :func:`capacity_exceeded` says so.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import Cancelled, ConvergenceError
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "LinearisedBranch",
    "ShaftEquilibrium",
    "branch_stability_map",
    "capacity_exceeded",
    "equilibria",
    "jacobians",
    "linear_eigenvalues",
    "linearised_branch",
    "newton",
    "stability_map",
    "stability_sweep",
]

_STEP = 1e-30  # complex-step size: exact derivatives, no truncation error


def _rows(omega: NDArray | float | None, count: int) -> NDArray | None:
    """Per-row speeds (count,) or None for the model's own speed."""
    return None if omega is None else np.broadcast_to(np.asarray(omega, dtype=float), (count,))


def stiffness_jacobian(model: ShaftModel, q: NDArray, omega: NDArray | None = None) -> NDArray:
    """K = dR/dq at rest, exact, for a batch of states q (B, ndof): shape (B, ndof, ndof)."""
    B, d = q.shape
    perturbed = (q[:, None, :] + 1j * _STEP * np.eye(d)[None]).reshape(B * d, d)
    zero = np.zeros((B * d, d))
    w = None if omega is None else np.repeat(_rows(omega, B), d)
    cols = model.residual(perturbed, zero, zero, w).imag.reshape(B, d, d) / _STEP
    return np.swapaxes(cols, 1, 2)


def linearise(
    model: ShaftModel, q: NDArray, omega: NDArray | None = None
) -> tuple[NDArray, NDArray, NDArray]:
    """K = dR/dq, C = dR/dq' at rest and M(q) for a batch of states (B, ndof); exact."""
    B, d = q.shape
    K = stiffness_jacobian(model, q, omega)
    base = np.repeat(q, d, axis=0)
    rates = np.broadcast_to(1j * _STEP * np.eye(d), (B, d, d)).reshape(B * d, d)
    w = None if omega is None else np.repeat(_rows(omega, B), d)
    cols = model.residual(base, rates, np.zeros((B * d, d)), w).imag.reshape(B, d, d) / _STEP
    return K, np.swapaxes(cols, 1, 2), model.mass_matrix(q)


def eigenvalues(K: NDArray, C: NDArray, M: NDArray) -> NDArray:
    """Eigenvalues (B, 2 ndof) of M x'' + C x' + K x = 0, batched."""
    B, d, _ = K.shape
    A = np.zeros((B, 2 * d, 2 * d))
    A[:, :d, d:] = np.eye(d)
    A[:, d:, :d] = -np.linalg.solve(M, K)
    A[:, d:, d:] = -np.linalg.solve(M, C)
    return np.linalg.eigvals(A)


def jacobians(model: ShaftModel, q: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """K, C and M at one state at rest ``q`` (ndof,); exact."""
    K, C, M = linearise(model, q[None])
    return K[0], C[0], M[0]


def linear_eigenvalues(model: ShaftModel, q: NDArray) -> NDArray:
    """Eigenvalues (1/s) of the linearisation about a state at rest ``q``."""
    return eigenvalues(*linearise(model, q[None]))[0]


def _scale(model: ShaftModel) -> float:
    """A force scale (N) for convergence tests: the centrifugal force of all unbalances."""
    p = model.params
    force = sum(m * ecc for m, ecc in zip(p.unbalance_mass, p.unbalance_eccentricity, strict=True))
    force += sum(p.balancer_mass[j] * p.balancer_eccentricity[j] for j in range(p.balancers))
    return max(force, 1e-6) * p.omega**2


def newton(
    model: ShaftModel,
    q0: NDArray,
    *,
    free: NDArray | None = None,
    tol: float = 1e-11,
    iters: int = 40,
    omega: NDArray | None = None,
) -> tuple[NDArray, NDArray, NDArray]:
    """Newton's method with backtracking on R(q, 0, 0) = 0, for a batch of starts.

    ``q0`` has shape (B, ndof); ``free`` masks the coordinates that may change (default:
    all); ``omega`` (B,) gives each start its own speed. Returns the states, the largest
    residual of each relative to the unbalance force scale, and whether each converged.
    """
    q = np.array(q0, dtype=float, ndmin=2)
    w = _rows(omega, q.shape[0])
    mask = np.ones(q.shape[1], dtype=bool) if free is None else np.asarray(free)
    scale = _scale(model)

    def norm(r):
        return np.max(np.abs(r[:, mask]), axis=1) / scale

    r = model.static_residual(q, w)
    current = norm(r)
    failed = np.zeros(q.shape[0], dtype=bool)
    for _ in range(iters):
        active = (current >= tol) & ~failed & np.isfinite(current)
        if not active.any():
            break
        idx = np.nonzero(active)[0]
        K = stiffness_jacobian(model, q[idx], None if w is None else w[idx])[:, mask][:, :, mask]
        try:
            step = np.linalg.solve(K, -r[idx][:, mask][..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = np.stack([_lstsq(k, -rr[mask]) for k, rr in zip(K, r[idx], strict=True)])
        t = np.ones(idx.size)
        pending = np.ones(idx.size, dtype=bool)
        while pending.any():
            trial = q[idx].copy()
            trial[:, mask] += t[:, None] * step
            sub = np.nonzero(pending)[0]
            r_trial = model.static_residual(trial[sub], None if w is None else w[idx[sub]])
            n_trial = norm(r_trial)
            better = n_trial < (1 - 1e-4 * t[sub]) * current[idx[sub]]
            done = sub[better]
            q[idx[done]] = trial[done]
            r[idx[done]] = r_trial[better]
            current[idx[done]] = n_trial[better]
            pending[done] = False
            t[sub[~better]] *= 0.5
            give_up = pending & (t < 1e-6)
            failed[idx[give_up]] = True
            pending &= ~give_up
    return q, current, current < tol


def _lstsq(A: NDArray, b: NDArray) -> NDArray:
    return np.linalg.lstsq(A, b, rcond=None)[0]


@dataclass(frozen=True)
class ShaftEquilibrium:
    """One equilibrium: state ``q`` (SI), eigenvalues (1/s), residual (relative), kind."""

    kind: str
    q: NDArray
    eigenvalues: NDArray
    residual: float
    amplitudes: dict[str, float]
    ball_angles: list[list[float]]

    @property
    def max_real_eigenvalue(self) -> float:
        return float(np.max(self.eigenvalues.real))

    @property
    def stable(self) -> bool:
        return self.max_real_eigenvalue < _neutral_tolerance(self.eigenvalues)

    @property
    def target_function_mm2(self) -> float:
        """rs1² + rb1² + rim1² in mm² (paper 000's target function; missing terms are 0)."""
        a = self.amplitudes
        return 1e6 * sum(a.get(k, 0.0) ** 2 for k in ("rs1", "rb1", "rim1"))

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "stable": self.stable,
            "max_real_eigenvalue": self.max_real_eigenvalue,
            "amplitudes": self.amplitudes,
            "ball_angles": self.ball_angles,
            "target_function_mm2": self.target_function_mm2,
            "residual": self.residual,
        }


def _neutral_tolerance(eigenvalues: NDArray) -> float:
    """Real parts below this count as zero (continua of equilibria, round-off)."""
    return 1e-9 * max(1.0, float(np.max(np.abs(eigenvalues))))


def station_whirl(model: ShaftModel, q: NDArray) -> dict[str, NDArray]:
    """Whirl radius (m) of every station, rs1, rs2, rb1.., rim1.., for states q (B, ndof)."""
    lay = model.layout
    names, nodes = [], []
    for name, where in (
        ("rs", lay.support_node),
        ("rb", lay.balancer_node),
        ("rim", lay.unbalance_node),
    ):
        names += [f"{name}{i + 1}" for i in range(len(where))]
        nodes += list(where)
    m = model.plane
    D = lay.beam.deflection_map[nodes].T  # (m, stations)
    radius = np.hypot(q[:, :m] @ D, q[:, m : 2 * m] @ D)
    return {name: radius[:, i] for i, name in enumerate(names)}


def ball_angle_rows(model: ShaftModel, q: NDArray) -> NDArray:
    """Ball angles (B, balancers, balls), rad in (-π, π], from the first unbalance."""
    p = model.params
    if not model.n_balls:
        return np.zeros((q.shape[0], 0, 0))
    ref = p.unbalance_angle[0] if p.unbalances else 0.0
    phi = np.pi - np.mod(np.pi - (q[:, model.ball_slice()] - ref), 2 * np.pi)
    return phi.reshape(q.shape[0], p.balancers, p.balls_per_balancer)


def station_amplitudes(model: ShaftModel, q: NDArray) -> dict[str, float]:
    """Whirl radius (m) of every station for one state q (ndof,)."""
    return {k: float(v[0]) for k, v in station_whirl(model, q[None]).items()}


def ball_angles(model: ShaftModel, q: NDArray) -> list[list[float]]:
    """Ball angles per balancer for one state, rad, from the first unbalance direction."""
    return ball_angle_rows(model, q[None])[0].tolist()


def capacity_exceeded(params: ShaftParams) -> bool:
    """True when all balls together cannot cancel the total static unbalance."""
    total = abs(_total_unbalance(params))
    capacity = sum(
        params.balls_per_balancer * params.ball_mass[j] * params.race_radius[j]
        for j in range(params.balancers)
    )
    return total > capacity * (1 + 1e-12)


def _starts(
    model: ShaftModel, directions: int = 4, spreads: tuple[float, ...] = (0.0, 0.6, 1.2, 1.9, 2.6)
):
    """Ball-angle starts: every balancer's balls spread about a direction."""
    p = model.params
    per = p.balls_per_balancer
    offsets = np.linspace(-1, 1, per) if per > 1 else np.zeros(1)
    choices = [(2 * np.pi * k / directions, s) for k in range(directions) for s in spreads]
    for combo in itertools.product(choices, repeat=p.balancers):
        yield np.concatenate([theta + spread * offsets for theta, spread in combo])


def _solve_from(model: ShaftModel, phi: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Newton from ball angles ``phi`` (B, n_balls): deflections first, then everything."""
    q = np.zeros((phi.shape[0], model.ndof))
    q[:, model.ball_slice()] = phi
    free = np.ones(model.ndof, dtype=bool)
    free[model.ball_slice()] = False
    q, _, _ = newton(model, q, free=free, iters=4)
    return newton(model, q)


def _same(model: ShaftModel, a: NDArray, b: NDArray) -> bool:
    """Equal states up to 2π in angles and the order of balls within a balancer."""
    s = model.ball_slice()
    if np.max(np.abs(a[: s.start] - b[: s.start])) > 1e-7 * (1e-6 + np.max(np.abs(a[: s.start]))):
        return False
    per = model.params.balls_per_balancer
    for j in range(model.params.balancers):
        pa = np.sort(np.mod(a[s][j * per : (j + 1) * per], 2 * np.pi))
        pb = np.sort(np.mod(b[s][j * per : (j + 1) * per], 2 * np.pi))
        d = np.abs(np.angle(np.exp(1j * (pa - pb))))
        if np.max(d) > 1e-6:
            return False
    return True


def equilibria(
    params: ShaftParams, *, balls: bool = True, starts: NDArray | None = None
) -> list[ShaftEquilibrium]:
    """Equilibria found from the starts, balanced first, then by whirl, with stability.

    ``starts`` are ball-angle starts (B, n_balls); by default a grid of directions and
    spreads per balancer. Raises :class:`ConvergenceError` if Newton's method converges
    from no start.
    """
    model = ShaftModel(params, balls=balls)
    found: list[tuple[NDArray, float]] = []
    if not model.n_balls:
        q, res, ok = newton(model, np.zeros((1, model.ndof)))
    else:
        phi = np.array(list(_starts(model))) if starts is None else np.atleast_2d(starts)
        q, res, ok = _solve_from(model, phi)
    for k in np.argsort(res):
        if ok[k] and not any(_same(model, q[k], other) for other, _ in found):
            found.append((q[k], float(res[k])))
    if not found:
        raise ConvergenceError("no equilibrium found: Newton's method converged from no start")
    no_ball_whirl = _reference_whirl(params)
    can_balance = model.n_balls > 0 and not capacity_exceeded(params)
    out = []
    for q, res in found:
        amplitudes = station_amplitudes(model, q)
        angles = ball_angles(model, q)
        perfect = max(amplitudes.values()) <= 1e-9 * no_ball_whirl
        kind = (
            "balanced"
            if can_balance and (perfect or _balls_oppose(params, angles))
            else "unbalanced"
        )
        out.append(
            ShaftEquilibrium(
                kind=kind,
                q=q,
                eigenvalues=linear_eigenvalues(model, q),
                residual=res,
                amplitudes=amplitudes,
                ball_angles=angles,
            )
        )
    out.sort(key=lambda e: (e.kind != "balanced", sum(a * a for a in e.amplitudes.values())))
    return out


def _total_unbalance(params: ShaftParams) -> complex:
    return complex(
        sum(
            m * ecc * np.exp(1j * g)
            for m, ecc, g in zip(
                params.unbalance_mass,
                params.unbalance_eccentricity,
                params.unbalance_angle,
                strict=True,
            )
        )
    )


def _balls_oppose(params: ShaftParams, angles: list[list[float]]) -> bool:
    """Every balancer's balls spread and pointing away from the total unbalance."""
    p = params.balls_per_balancer
    U = _total_unbalance(params)
    ref = params.unbalance_angle[0] if params.unbalances else 0.0
    for phis in angles:
        R = complex(np.sum(np.exp(1j * (np.asarray(phis) + ref))))
        if not 0.05 * p < abs(R) < p * (1 - 1e-3):
            return False
        if U != 0 and (R * U.conjugate()).real >= 0:
            return False
    return True


def _reference_whirl(params: ShaftParams) -> float:
    """Largest station whirl without balls at rest-frame equilibrium (a scale, m)."""
    model = ShaftModel(params, balls=False)
    q, _, _ = newton(model, np.zeros((1, model.ndof)))
    return max(max(station_amplitudes(model, q[0]).values()), 1e-12)


def balanced_equilibrium(
    params: ShaftParams, start: NDArray | None = None, *, search: bool = True
) -> ShaftEquilibrium | None:
    """The balanced equilibrium with the least whirl, or None if there is none (at once
    when the balls cannot cancel the unbalance: :func:`capacity_exceeded`).

    With ``start`` (a state near it, e.g. at a neighbouring speed, or
    :meth:`LinearisedBranch.state_at`) Newton's method is tried from there first (a few
    milliseconds); the full search of :func:`equilibria` (0.1 s to seconds) is the
    fallback unless ``search`` is False (then None means only that Newton's method did not
    reach a balanced state from ``start``).
    """
    if capacity_exceeded(params):
        return None
    if start is not None:
        model = ShaftModel(params)
        q, res, ok = newton(model, start[None])
        if ok[0] and _is_balanced(params, model, q[0]):
            return ShaftEquilibrium(
                "balanced",
                q[0],
                linear_eigenvalues(model, q[0]),
                float(res[0]),
                station_amplitudes(model, q[0]),
                ball_angles(model, q[0]),
            )
    if not search:
        return None
    model = ShaftModel(params)
    try:
        found = equilibria(params, starts=_balanced_starts(model, diagonal=True))
        if not any(e.kind == "balanced" for e in found):
            found = equilibria(params, starts=_balanced_starts(model))
        if not any(e.kind == "balanced" for e in found):
            found = equilibria(params)
    except ConvergenceError:
        return None
    return next((e for e in found if e.kind == "balanced"), None)


def _is_balanced(params: ShaftParams, model: ShaftModel, q: NDArray) -> bool:
    """The balanced kind of the module docstring, for a state at rest."""
    if model.n_balls == 0 or capacity_exceeded(params):
        return False
    if _balls_oppose(params, ball_angles(model, q)):
        return True
    return max(station_amplitudes(model, q).values()) <= 1e-9 * _reference_whirl(params)


def _balanced_starts(
    model: ShaftModel, spreads=(0.4, 0.8, 1.2, 1.6, 2.0), diagonal: bool = False
) -> NDArray:
    """Ball-angle starts near the balanced family: every balancer's balls spread about the
    direction opposite the total unbalance (``diagonal``: the same spread in all)."""
    p = model.params
    per = p.balls_per_balancer
    offsets = np.linspace(-1, 1, per) if per > 1 else np.zeros(1)
    ref = p.unbalance_angle[0] if p.unbalances else 0.0
    theta = np.angle(_total_unbalance(p)) + np.pi - ref
    if not diagonal and len(spreads) ** p.balancers <= 125:
        combos = list(itertools.product(spreads, repeat=p.balancers))
    else:
        combos = [(s,) * p.balancers for s in spreads]
    return np.array([np.concatenate([theta + s * offsets for s in combo]) for combo in combos])


def _continued(model: ShaftModel, q: NDArray, w_from: float, w_to: float, depth: int = 0):
    """Newton at ``w_to`` from the solution ``q`` at ``w_from``, halving the step on failure."""
    q_new, _, ok = newton(model, q[None], iters=12, omega=np.array([w_to]))
    if ok[0]:
        return q_new[0]
    if depth >= 6:
        return None
    w_mid = 0.5 * (w_from + w_to)
    q_mid = _continued(model, q, w_from, w_mid, depth + 1)
    return None if q_mid is None else _continued(model, q_mid, w_mid, w_to, depth + 1)


def balanced_branch(
    params: ShaftParams,
    omegas: NDArray,
    coarse: int = 8,
    *,
    search: bool = True,
    cancelled: Callable[[], bool] | None = None,
    start: NDArray | None = None,
) -> NDArray:
    """States (len(ω), ndof) of the balanced equilibrium along the speeds; NaN rows where
    it does not exist or cannot be followed.

    It is searched for at the speed nearest the preset's own (where the balancer is meant
    to work) and followed from there up and down: by continuation over every
    ``coarse``-th speed (halving steps where Newton fails, searching again where the
    branch is lost), then at the speeds in between all at once by Newton's method from
    the interpolated states. Speeds beyond a point where it cannot be followed are NaN.

    With ``search`` False a lost branch is not searched for again (each such search takes
    0.1 s to seconds, and one that finds nothing the longest): the states are those of
    ``search=True`` where found, and NaN from where continuation alone loses the branch.
    ``cancelled()``, if given, is polled before each speed followed, each search and the
    Newton's method at the speeds in between; it returning True raises
    :class:`~autobalancer.errors.Cancelled`. ``start``, a state near
    the balanced one at the first speed (e.g. of a branch of nearby parameters), is tried
    there by Newton's method before the search (where several balanced states exist, it
    may reach another one than the search).
    """

    def check() -> None:
        if cancelled is not None and cancelled():
            raise Cancelled("balanced branch cancelled")

    omegas = np.asarray(omegas, dtype=float)
    model = ShaftModel(params)
    out = np.full((omegas.size, model.ndof), np.nan)
    if omegas.size == 0:
        return out
    k0 = int(np.argmin(np.abs(omegas - params.omega)))
    if start is not None and np.shape(start) != (model.ndof,):
        start = None  # of another model (other coordinates): not a start here
    eq = balanced_equilibrium(params.replace(omega=float(omegas[k0])), start)
    if eq is None:
        return out
    out[k0] = eq.q

    def follow(k_from: int, k_to: int) -> NDArray | None:
        """Continue to speed k_to; a search there when the branch was lost."""
        q = _continued(model, out[k_from], omegas[k_from], omegas[k_to])
        here = params.replace(omega=float(omegas[k_to]))
        if q is not None and _is_balanced(here, model, q):
            return q
        if not search:
            return None
        check()
        found = balanced_equilibrium(here)
        return None if found is None else found.q

    for order in (np.arange(k0, omegas.size), np.arange(k0, -1, -1)):
        anchors = [0]  # positions in `order`
        for i in [*range(coarse, order.size, coarse), order.size - 1]:
            if i <= anchors[-1]:
                continue
            check()
            q = follow(order[anchors[-1]], order[i])
            if q is None:
                break
            out[order[i]] = q
            anchors.append(i)
        between = np.array([i for i in range(anchors[-1] + 1) if i not in anchors], dtype=int)
        check()
        if between.size:
            ks = order[between]
            ka = order[anchors]
            sort = np.argsort(omegas[ka])
            guesses = np.stack(
                [
                    np.interp(omegas[ks], omegas[ka][sort], out[ka[sort], j])
                    for j in range(model.ndof)
                ],
                -1,
            )
            q, _, ok = newton(model, guesses, iters=12, omega=omegas[ks])
            for j, i in enumerate(between):  # in order, so the neighbour is solved by now
                here = params.replace(omega=float(omegas[order[i]]))
                if ok[j] and _is_balanced(here, model, q[j]):
                    out[order[i]] = q[j]
                elif not np.isnan(out[order[i - 1], 0]):
                    q_i = follow(order[i - 1], order[i])
                    if q_i is not None:
                        out[order[i]] = q_i
    return out


@dataclass(frozen=True)
class LinearisedBranch:
    r"""The balanced branch over drive speeds, linearised at every speed where it was found.

    :math:`M\,\Delta\ddot q + C\,\Delta\dot q + K\,\Delta q = 0` with ``stiffness`` K,
    ``damping`` C (with the ball drag ``drag`` of the parameters it was computed for) and
    ``mass`` M, each (found speeds, ndof, ndof). The equilibria do not depend on the ball
    drag D (it acts on velocities only), and C is linear in it (the term :math:`D\dot\varphi`),
    so :meth:`growth` gives the stability for any other D without solving again.

    Attributes
    ----------
    omega : NDArray
        Drive speeds (S,), rad/s.
    states : NDArray
        Balanced states (S, ndof); NaN rows where the branch was not found.
    stiffness, damping, mass : NDArray
        K, C, M at the speeds where it was found, (F, ndof, ndof).
    balls : slice
        The ball coordinates among the ndof.
    drag : NDArray
        Fluid drag D of every ball coordinate in ``damping``, N m s.
    """

    omega: NDArray
    states: NDArray
    stiffness: NDArray
    damping: NDArray
    mass: NDArray
    balls: slice
    drag: NDArray

    @property
    def found(self) -> NDArray:
        """Where the balanced state was found (S,) bool."""
        return ~np.isnan(self.states[:, 0])

    def state_at(self, omega: float) -> NDArray | None:
        """A start for Newton's method at speed ``omega`` (rad/s; the speeds ascending): the
        branch interpolated linearly between the two speeds around it, or None outside the
        speeds or where it was not found at either."""
        w = self.omega
        if w.size < 2 or not w[0] <= omega <= w[-1]:
            return None
        hi = int(np.clip(np.searchsorted(w, omega), 1, w.size - 1))
        lo = hi - 1
        if not (self.found[lo] and self.found[hi]):
            return None
        t = (omega - w[lo]) / (w[hi] - w[lo])
        return (1.0 - t) * self.states[lo] + t * self.states[hi]

    def thinned(self, step: int) -> LinearisedBranch:
        """The branch at every ``step``-th speed (the first and every step-th after it)."""
        chosen = np.arange(self.omega.size)[::step]
        rows = np.searchsorted(np.flatnonzero(self.found), chosen[self.found[chosen]])
        return LinearisedBranch(
            self.omega[::step],
            self.states[::step],
            self.stiffness[rows],
            self.damping[rows],
            self.mass[rows],
            self.balls,
            self.drag,
        )

    def growth(self, ball_damping: float | NDArray | None = None) -> tuple[NDArray, NDArray]:
        """max Re(λ) (S,), 1/s, NaN where no balanced state, and stability (S,) bool, with
        the ball drag ``ball_damping`` (N m s: one value for every ball, or one per ball
        coordinate; None: the drag it was computed with)."""
        growth = np.full(self.omega.size, np.nan)
        stable = np.zeros(self.omega.size, dtype=bool)
        if not self.found.any():
            return growth, stable
        C = self.damping
        if ball_damping is not None:
            C = C.copy()
            idx = np.arange(self.balls.start, self.balls.stop)
            C[:, idx, idx] += (
                np.broadcast_to(np.asarray(ball_damping, float), idx.shape) - self.drag
            )
        lam = eigenvalues(self.stiffness, C, self.mass)
        largest = lam.real.max(axis=1)
        tol = 1e-9 * np.maximum(1.0, np.abs(lam).max(axis=1))
        growth[self.found] = largest
        stable[self.found] = largest < tol
        return growth, stable

    def sweep(self, ball_damping: float | NDArray | None = None) -> dict[str, list]:
        """:meth:`growth` as :func:`stability_sweep` returns it (lists, None for NaN)."""
        growth, stable = self.growth(ball_damping)
        return {
            "omega": self.omega.tolist(),
            "max_real_eigenvalue": [None if np.isnan(g) else float(g) for g in growth],
            "stable": [bool(s) for s in stable],
        }


def linearised_branch(
    params: ShaftParams,
    omegas: NDArray,
    *,
    search: bool = True,
    cancelled: Callable[[], bool] | None = None,
    start: NDArray | None = None,
) -> LinearisedBranch:
    """:func:`balanced_branch` over ``omegas`` (rad/s), linearised where it was found
    (``search``, ``cancelled`` and ``start`` as there)."""
    omegas = np.asarray(omegas, dtype=float)
    model = ShaftModel(params)
    states = balanced_branch(params, omegas, search=search, cancelled=cancelled, start=start)
    found = ~np.isnan(states[:, 0])
    if cancelled is not None and cancelled():
        raise Cancelled("balanced branch cancelled")
    if found.any():
        K, C, M = linearise(model, states[found], omegas[found])
    else:
        K = C = M = np.zeros((0, model.ndof, model.ndof))
    return LinearisedBranch(omegas, states, K, C, M, model.ball_slice(), model.ball_drag())


def stability_sweep(params: ShaftParams, omegas: NDArray) -> dict[str, list]:
    """max Re(λ) of the balanced equilibrium over drive speeds (Fig. 5a).

    The balanced branch is followed by :func:`balanced_branch` and linearised at all
    speeds at once (:func:`linearised_branch`). Returns lists ``omega``,
    ``max_real_eigenvalue`` (None where the balanced equilibrium does not exist or cannot
    be followed) and ``stable``.
    """
    return linearised_branch(params, omegas).sweep()


def stability_map(params: ShaftParams, omegas: NDArray, dampings: NDArray) -> dict[str, NDArray]:
    """max Re(λ) of the balanced state over speeds and ball drags D (Fig. 5b).

    Returns ``omega`` (rad/s), ``ball_damping`` (N m s, applied to every balancer),
    ``max_real_eigenvalue`` (len(D) x len(ω), NaN where no balanced equilibrium) and
    ``stable`` of the same shape.
    """
    return branch_stability_map(linearised_branch(params, omegas), dampings)


def branch_stability_map(branch: LinearisedBranch, dampings: NDArray) -> dict[str, NDArray]:
    """:func:`stability_map` of an already linearised branch over ball drags ``dampings``."""
    dampings = np.asarray(dampings, dtype=float)
    rows = [branch.growth(d) for d in dampings]
    shape = (dampings.size, branch.omega.size)
    return {
        "omega": branch.omega,
        "ball_damping": dampings,
        "max_real_eigenvalue": np.array([g for g, _ in rows]).reshape(shape),
        "stable": np.array([s for _, s in rows]).reshape(shape),
    }
