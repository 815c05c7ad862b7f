r"""Finite beam elements of a rotating shaft (autobalancer.shaft.elements).

Steel throughout: E = 211 GPa, ν = 0.3 (G = E / 2.6), ρ = 7810 kg/m³, L = 1 m; a slender
shaft (radius 10 mm, L/D = 50) for the Euler-Bernoulli checks and a thick one (radius
100 mm, L/D = 5) where shear and rotary inertia matter.
"""

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from autobalancer.errors import ParameterError
from autobalancer.shaft.elements import (
    ShaftMatrices,
    assemble,
    element_matrices,
    gyroscopic_8,
    shear_coefficient,
    two_plane,
)

E, NU, RHO, LENGTH = 211e9, 0.3, 7810.0, 1.0
G = E / (2 * (1 + NU))
SLENDER, THICK = 0.01, 0.1
KAPPA = shear_coefficient(E, G, THICK)
MESHES = (2, 4, 8, 16, 32)


def _section(radius: float) -> tuple[float, float]:
    return np.pi * radius**2, np.pi * radius**4 / 4


def _frequencies(m: ShaftMatrices, fixed: list[int], skip: int = 0, count: int = 3):
    """Natural frequencies (rad/s) of one plane with the coordinates ``fixed`` held at 0."""
    free = np.setdiff1d(np.arange(m.stiffness.shape[0]), fixed)
    lam = scipy.linalg.eigh(
        m.stiffness[np.ix_(free, free)],
        m.mass[np.ix_(free, free)],
        eigvals_only=True,
        subset_by_index=[0, skip + count - 1],
    )
    return np.sqrt(lam[skip:])


def _pinned(n: int) -> list[int]:
    return [0, 2 * n]


def _errors(exact, shaft) -> np.ndarray:
    """Relative errors (mesh, mode) of ``shaft(elements) -> frequencies`` over MESHES."""
    return np.array([shaft(n) / exact - 1 for n in MESHES])


def _mesh(n: int) -> np.ndarray:
    return np.linspace(0.0, LENGTH, n + 1)


def _timoshenko_simply_supported(mode: int, radius: float, kappa: float) -> float:
    r"""Exact lower frequency (rad/s) of mode ``mode`` of a simply supported Timoshenko beam.

    From :math:`\rho A\ddot w = \kappa G A(w'' - \psi')` and
    :math:`\rho I\ddot\psi = EI\psi'' + \kappa G A(w' - \psi)`, with
    :math:`w = W\sin kz\,e^{i\omega t}`, :math:`\psi = \Psi\cos kz\,e^{i\omega t}`,
    :math:`k = n\pi/L` (w = 0 and moment :math:`EI\psi' = 0` at both ends):

    .. math:: (\kappa G A k^2 - \rho A\omega^2)(EIk^2 + \kappa G A - \rho I\omega^2)
        = (\kappa G A k)^2,

    i.e. (divided by :math:`\kappa G A`)

    .. math:: \frac{\rho^2 I}{\kappa G}\omega^4
        - \Big(\rho A + \rho I k^2\big(1 + \frac{E}{\kappa G}\big)\Big)\omega^2
        + EIk^4 = 0,

    a quadratic in :math:`\omega^2` whose lower root is the bending frequency.
    """
    area, inertia = _section(radius)
    k = mode * np.pi / LENGTH
    a = RHO**2 * inertia / (kappa * G)
    b = RHO * area + RHO * inertia * k**2 * (1 + E / (kappa * G))
    c = E * inertia * k**4
    return np.sqrt((b - np.sqrt(b * b - 4 * a * c)) / (2 * a))


# ---------------------------------------------------------------- element properties


@pytest.mark.parametrize("kappa", [None, KAPPA], ids=["euler-bernoulli", "timoshenko"])
@pytest.mark.parametrize("rotary", [True, False], ids=["rotary", "no-rotary"])
def test_element_matrices(kappa, rotary):
    area, inertia = _section(THICK)
    L = 0.2  # thick element: φ ≈ 2.2 for Timoshenko
    el = element_matrices(E, G, RHO, area, inertia, L, shear_factor=kappa, rotary_inertia=rotary)
    K, M = el.stiffness, el.mass
    assert np.allclose(K, K.T, rtol=0, atol=1e-12 * abs(K).max())
    assert np.allclose(M, M.T, rtol=0, atol=1e-12 * abs(M).max())
    translation, rotation = np.array([1.0, 0, 1, 0]), np.array([0.0, 1, L, 1])
    assert abs(K @ translation).max() < 1e-12 * abs(K).max()
    assert abs(K @ rotation).max() < 1e-12 * abs(K).max()
    # exactly two zero eigenvalues: in units scaled to EI/L³ the others are O(1)
    scale = np.diag([1, 1 / L, 1, 1 / L])
    eigenvalues = np.linalg.eigvalsh(scale @ K @ scale / (E * inertia / L**3))
    assert np.sum(abs(eigenvalues) < 1e-10) == 2
    assert np.sort(eigenvalues)[2] > 1
    assert np.linalg.eigvalsh(scale @ M @ scale).min() > 0
    assert translation @ M @ translation == pytest.approx(RHO * area * L, rel=1e-13)
    # rigid rotation w = z, θ = 1: ρAL³/3, plus ρIL with rotary inertia
    expected = RHO * area * L**3 / 3 + (RHO * inertia * L if rotary else 0.0)
    assert rotation @ M @ rotation == pytest.approx(expected, rel=1e-13)
    assert (el.shear_parameter > 0.5) == (kappa is not None)


@pytest.mark.parametrize("kappa", [None, KAPPA], ids=["euler-bernoulli", "timoshenko"])
def test_cantilever_tip_deflection(kappa):
    """One element clamped at node 1 is exact: PL³/(3EI) + PL/(κGA) under a tip load."""
    area, inertia = _section(THICK)
    L, P = 0.3, 1e4
    K = element_matrices(E, G, RHO, area, inertia, L, shear_factor=kappa).stiffness
    w2, theta2 = np.linalg.solve(K[2:, 2:], [P, 0.0])
    shear = 0.0 if kappa is None else P * L / (kappa * G * area)
    assert w2 == pytest.approx(P * L**3 / (3 * E * inertia) + shear, rel=1e-12)
    assert theta2 == pytest.approx(P * L**2 / (2 * E * inertia), rel=1e-12)


def test_massless_element():
    area, inertia = _section(SLENDER)
    el = element_matrices(E, G, 0.0, area, inertia, 0.1)
    assert not el.mass.any() and not el.gyroscopic.any()


def test_two_plane_and_gyroscopic_8():
    area, inertia = _section(THICK)
    el = element_matrices(E, G, RHO, area, inertia, 0.2, shear_factor=KAPPA)
    K8, G8 = two_plane(el.stiffness), gyroscopic_8(el)
    assert np.array_equal(K8[:4, :4], el.stiffness) and np.array_equal(K8[4:, 4:], el.stiffness)
    assert not K8[:4, 4:].any() and not K8[4:, :4].any()
    assert np.array_equal(G8, -G8.T) and abs(G8).max() > 0
    assert np.array_equal(G8[:4, 4:], el.gyroscopic)
    # the polar inertia is twice the rotary one
    rotary = (
        el.mass
        - element_matrices(
            E, G, RHO, area, inertia, 0.2, shear_factor=KAPPA, rotary_inertia=False
        ).mass
    )
    assert np.allclose(el.gyroscopic, 2 * rotary, rtol=1e-13, atol=0)


def test_shear_coefficient():
    assert shear_coefficient(E, G, 0.05) == pytest.approx(6 * 1.3 / (7 + 6 * 0.3), rel=1e-12)
    assert shear_coefficient(E, G, 0.05, 1e-9) == pytest.approx(shear_coefficient(E, G, 0.05))
    thin = shear_coefficient(E, G, 0.05, 0.05 * (1 - 1e-9))
    assert thin == pytest.approx(2 * 1.3 / (4 + 3 * 0.3), rel=1e-8)
    assert np.allclose(
        shear_coefficient(E, G, [0.05, 0.05], [0.0, 0.03]),
        [shear_coefficient(E, G, 0.05), shear_coefficient(E, G, 0.05, 0.03)],
    )


def test_assemble_per_element_sections():
    """A stepped hollow shaft: total mass and rigid modes of the assembly."""
    z = np.array([0.0, 0.2, 0.5, 1.0])
    ro, ri = np.array([0.02, 0.03, 0.025]), np.array([0.0, 0.01, 0.005])
    m = assemble(z, E, G, RHO, ro, ri, shear_factor=shear_coefficient(E, G, ro, ri))
    assert m.stiffness.shape == m.mass.shape == (8, 8)
    translation = np.tile([1.0, 0.0], 4)
    rotation = np.column_stack([z, np.ones(4)]).ravel()
    volume = np.sum(np.pi * (ro**2 - ri**2) * np.diff(z))
    assert translation @ m.mass @ translation == pytest.approx(RHO * volume, rel=1e-13)
    assert abs(m.stiffness @ translation).max() < 1e-9 * abs(m.stiffness).max()
    assert abs(m.stiffness @ rotation).max() < 1e-9 * abs(m.stiffness).max()
    G4 = m.gyroscopic_two_plane
    assert G4.shape == (16, 16) and np.array_equal(G4, -G4.T)
    assert np.array_equal(two_plane(m.mass)[8:, 8:], m.mass)


# ---------------------------------------------------------------- convergence at rest


def test_pinned_pinned_euler_bernoulli():
    """ω_n = (nπ/L)² √(EI/ρA), approached from above, monotonically, < 1e-4 at 32."""
    area, inertia = _section(SLENDER)
    exact = (np.arange(1, 4) * np.pi / LENGTH) ** 2 * np.sqrt(E * inertia / (RHO * area))
    errors = _errors(
        exact,
        lambda n: _frequencies(
            assemble(_mesh(n), E, G, RHO, SLENDER, rotary_inertia=False), _pinned(n)
        ),
    )
    assert np.all(errors >= 0)
    assert np.all(np.diff(errors, axis=0) < 0)
    assert errors[-1].max() < 1e-4


def test_free_free_euler_bernoulli():
    """ω_n = β_n² √(EI/ρA), β_n L = 4.730041, 7.853205, 10.995608; rigid modes skipped."""
    area, inertia = _section(SLENDER)
    beta = np.array([4.730041, 7.853205, 10.995608]) / LENGTH
    exact = beta**2 * np.sqrt(E * inertia / (RHO * area))
    errors = _errors(
        exact,
        lambda n: _frequencies(
            assemble(_mesh(n), E, G, RHO, SLENDER, rotary_inertia=False), [], skip=2
        ),
    )
    assert np.all(errors >= -1e-6)  # β_n L are given to 7 digits
    assert np.all(np.diff(errors, axis=0) < 0)
    assert errors[-1].max() < 1e-4


def test_pinned_pinned_timoshenko():
    """Against the exact simply supported Timoshenko beam (L/D = 5).

    The element's shear strain is constant along it (exact in statics), so the frequencies
    converge as h² (not h⁴ like Euler-Bernoulli): the error quarters per halving, and at 32
    elements it is < 1e-3 for modes 1 and 2 and about 1.2e-3 for mode 3.
    """
    exact = np.array([_timoshenko_simply_supported(n, THICK, KAPPA) for n in (1, 2, 3)])
    area, inertia = _section(THICK)
    euler_bernoulli = (np.arange(1, 4) * np.pi / LENGTH) ** 2 * np.sqrt(E * inertia / (RHO * area))
    assert np.all(exact < 0.98 * euler_bernoulli)  # shear and rotary inertia matter
    errors = _errors(
        exact,
        lambda n: _frequencies(
            assemble(_mesh(n), E, G, RHO, THICK, shear_factor=KAPPA), _pinned(n)
        ),
    )
    assert np.all(errors >= 0)
    assert np.all(np.diff(errors, axis=0) < 0)
    assert np.all(abs(errors[-2] / errors[-1] - 4) < 0.1)
    assert errors[-1, :2].max() < 1e-3 and errors[-1, 2] < 1.5e-3


def test_free_free_timoshenko():
    """Against 256 elements: second-order convergence, 32 elements within 2e-3 (1.2e-4 for
    mode 1); the Euler-Bernoulli shaft is off by more than 1 %."""

    def shaft(n: int, kappa=KAPPA, rotary=True):
        m = assemble(_mesh(n), E, G, RHO, THICK, shear_factor=kappa, rotary_inertia=rotary)
        return _frequencies(m, [], skip=2)

    reference = shaft(256)
    errors = _errors(reference, shaft)
    assert np.all(errors > 0) and np.all(np.diff(errors, axis=0) < 0)
    # with the 256-element reference the ratio of the errors at 16 and 32 is 255/63 = 4.05
    assert np.all(abs(errors[-2] / errors[-1] - 255 / 63) < 0.1)
    assert errors[-1, 0] < 1.2e-4 and errors[-1].max() < 2e-3
    assert np.all(shaft(32, None, False) / reference - 1 > 0.01)


# ---------------------------------------------------------------- gyroscopic


def _whirl(m: ShaftMatrices, speed: float, fixed: list[int], count: int):
    r"""The ``count`` lowest whirl frequencies (rad/s, ascending) of both planes at ``speed``,
    and whether each is forward (its orbit turns with the spin).

    :math:`M\ddot q + \Omega G_4\dot q + Kq = 0` in the state :math:`s = (\dot q, q)`,

    .. math:: \begin{bmatrix} M & 0 \\ 0 & K \end{bmatrix}\dot s
        = \begin{bmatrix} -\Omega G_4 & -K \\ K & 0 \end{bmatrix} s,

    the right matrix A skew, the left B positive definite once the shaft is held (no rigid
    modes): with :math:`s \propto e^{i\omega t}` it is the Hermitian pencil
    :math:`-iAs = \omega Bs`, all ω real, in pairs ±ω; the 2 ``count`` nearest 0 are
    found by shift-invert Lanczos (sparse: fast whatever the load on the BLAS threads).
    """
    n = m.stiffness.shape[0]
    K, M, Gy = two_plane(m.stiffness), two_plane(m.mass), m.gyroscopic_two_plane
    free = np.setdiff1d(np.arange(2 * n), [*fixed, *(n + i for i in fixed)])
    K, M, Gy = (a[np.ix_(free, free)] for a in (K, M, Gy))
    zero = np.zeros_like(K)
    A = np.block([[-speed * Gy, -K], [K, zero]])
    B = np.block([[M, zero], [zero, K]])
    omega, vectors = scipy.sparse.linalg.eigsh(
        scipy.sparse.csc_array(-1j * A), 2 * count, scipy.sparse.csc_array(B), sigma=0.0
    )
    positive = np.flatnonzero(omega > 0)
    positive = positive[np.argsort(omega[positive])]
    q = vectors[free.size :, positive]
    x, y = q[(free < n) & (free % 2 == 0)], q[(free >= n) & (free % 2 == 0)]
    # x = Re(X e^{iωt}), y = Re(Y e^{iωt}): the mean of x ẏ − y ẋ is ω Im(X conj(Y))
    forward = np.sum(x * y.conj(), axis=0).imag > 0
    return omega[positive], forward


def test_whirl_splits_with_speed():
    """Pinned-pinned: at Ω = 0 each mode is double (both planes) and equal to the one-plane
    frequency; spinning, the forward whirl of every mode rises and the backward falls."""
    n = 16
    m = assemble(_mesh(n), E, G, RHO, THICK, shear_factor=KAPPA)
    at_rest = _frequencies(m, _pinned(n))
    still, _ = _whirl(m, 0.0, _pinned(n), 6)
    assert np.allclose(still[0:6:2], at_rest, rtol=1e-9)
    assert np.allclose(still[1:6:2], at_rest, rtol=1e-9)
    spinning, forward = _whirl(m, at_rest[0], _pinned(n), 6)
    assert np.all(spinning[0::2] < at_rest * (1 - 1e-3))
    assert np.all(spinning[1::2] > at_rest * (1 + 1e-3))
    assert not forward[0::2].any() and forward[1::2].all()
    G4 = m.gyroscopic_two_plane
    assert np.array_equal(G4, -G4.T)


def test_spinning_rayleigh_beam():
    r"""Whirl of a simply supported spinning Rayleigh beam (rotary inertia, no shear).

    With :math:`r = x + iy` the equations of motion (polar inertia :math:`\rho J = 2\rho I`)

    .. math:: \rho A\ddot x - \rho I\ddot x'' - \Omega\rho J\dot y'' + EIx'''' = 0, \qquad
        \rho A\ddot y - \rho I\ddot y'' + \Omega\rho J\dot x'' + EIy'''' = 0

    combine to :math:`\rho A\ddot r - \rho I\ddot r'' + i\Omega\rho J\dot r'' + EIr'''' = 0`,
    and :math:`r = \sin kz\,e^{i\omega t}` (forward whirl for ω > 0) gives

    .. math:: (\rho A + \rho I k^2)\,\omega^2 - 2\rho I k^2\Omega\,\omega - EIk^4 = 0:

    forward :math:`\omega_f` the positive root, backward :math:`\omega_b` minus the negative.
    """
    area, inertia = _section(THICK)
    k = np.pi / LENGTH
    a, c = RHO * area + RHO * inertia * k**2, E * inertia * k**4
    omega_1 = np.sqrt(c / a)
    speed = 3 * omega_1
    b = 2 * RHO * inertia * k**2 * speed
    root = np.sqrt(b * b + 4 * a * c)
    backward, forward_exact = (root - b) / (2 * a), (root + b) / (2 * a)
    assert forward_exact / backward > 1.1  # the split is large (1.155)
    n = 32
    m = assemble(_mesh(n), E, G, RHO, THICK)
    frequencies, forward = _whirl(m, speed, _pinned(n), 2)
    assert frequencies[0] / backward - 1 == pytest.approx(0, abs=1e-3)
    assert frequencies[1] / forward_exact - 1 == pytest.approx(0, abs=1e-3)
    assert not forward[0] and forward[1]


# ---------------------------------------------------------------- input checks


@pytest.mark.parametrize(
    ("name", "changes"),
    [
        ("E", {"E": -1.0}),
        ("E", {"E": np.inf}),
        ("G", {"G": 0.0}),
        ("rho", {"rho": -1.0}),
        ("rho", {"rho": np.nan}),
        ("area", {"area": 0.0}),
        ("inertia", {"inertia": -1e-8}),
        ("length", {"length": 0.0}),
        ("shear_factor", {"shear_factor": 0.0}),
        ("E", {"E": "steel"}),
    ],
)
def test_element_input_errors(name, changes):
    arguments = {"E": E, "G": G, "rho": RHO, "area": 1e-3, "inertia": 1e-8, "length": 0.1}
    with pytest.raises(ParameterError, match=rf"^{name} "):
        element_matrices(**(arguments | changes))


@pytest.mark.parametrize(
    ("name", "changes"),
    [
        ("radius_inner", {"radius_inner": 0.02}),
        ("radius_inner", {"radius_inner": 0.03}),
        ("radius_inner", {"radius_inner": -0.001}),
        ("radius_outer", {"radius_outer": [0.02, 0.02]}),
        ("radius_outer", {"radius_outer": -0.02}),
        ("z", {"z": [0.0, 0.5, 0.4, 1.0]}),
        ("z", {"z": [0.0]}),
        ("E", {"E": 0.0}),
        ("rho", {"rho": -RHO}),
        ("shear_factor", {"shear_factor": [0.8, 0.8]}),
    ],
)
def test_assemble_input_errors(name, changes):
    arguments = {"z": [0.0, 0.5, 0.7, 1.0], "E": E, "G": G, "rho": RHO, "radius_outer": 0.02}
    with pytest.raises(ParameterError, match=rf"^{name} "):
        assemble(**(arguments | changes))


def test_massless_shaft_is_allowed():
    m = assemble(_mesh(4), E, G, 0.0, SLENDER)
    assert not m.mass.any() and m.stiffness.any()
