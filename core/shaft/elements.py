r"""Finite beam elements of a rotating shaft: stiffness, mass and gyroscopic matrices.

A two-node element of length :math:`L` (m) carries in each bending plane the deflection
:math:`w` (m) and the slope :math:`\theta` (rad) at both ends, in the order
:math:`(w_1, \theta_1, w_2, \theta_2)`. For an Euler-Bernoulli element (no shear)
:math:`\theta = dw/dz`; for a Timoshenko element :math:`\theta` is the rotation of the
cross-section, which differs from :math:`dw/dz` by the shear angle. The matrices are those
of Friswell, Penny, Garvey & Lees, *Dynamics of Rotating Machines* (2010), §5.4, and
Nelson (1980), derived from the static (interdependent) Timoshenko shape functions with
the shear parameter

.. math:: \phi = \frac{12\,EI}{\kappa G A L^2}

(:math:`\phi = 0` is the Euler-Bernoulli element); the cross-section is axisymmetric, so
its polar second moment of area is :math:`2I`.

**Both planes.** The shaft spins at :math:`\Omega` (rad/s) about the fixed :math:`z` axis,
positive from :math:`x` towards :math:`y`. In fixed coordinates each node has the
deflections :math:`x, y` and the slopes :math:`\theta_x = dx/dz`, :math:`\theta_y = dy/dz`
(section rotations for Timoshenko). Slopes, not rotations, are the coordinates of both
planes, so the stiffness and mass of the y-z plane are those of the x-z plane: the
section's rotations about the axes are :math:`\beta_x = -\theta_y` and
:math:`\beta_y = +\theta_x`, and that sign is carried by the gyroscopic matrix alone.
With the coordinates of the x-z plane first and those of the y-z plane after them,

.. math:: q = (x_1, \theta_{x1}, x_2, \theta_{x2},\; y_1, \theta_{y1}, y_2, \theta_{y2}),
    \qquad M_8\ddot q + \Omega\,G_8\dot q + K_8 q = f,

.. math:: K_8 = \begin{bmatrix} K & 0 \\ 0 & K \end{bmatrix}, \quad
    M_8 = \begin{bmatrix} M & 0 \\ 0 & M \end{bmatrix}, \quad
    G_8 = \begin{bmatrix} 0 & G \\ -G & 0 \end{bmatrix} = -G_8^T,

with :math:`G` the 4 × 4 :attr:`BeamElement.gyroscopic`. It follows from the spin angular
momentum :math:`\rho\,2I\,\Omega` per unit length along the tilted axis
:math:`(\theta_x, \theta_y, 1)`: its rate :math:`\rho\,2I\,\Omega(\dot\theta_x,
\dot\theta_y)` enters the balance of moments about :math:`(x, y)`, and those moments are
:math:`(-Q_{\theta_y}, Q_{\theta_x})` in terms of the generalised forces on the slopes
(virtual work :math:`M_x\delta\beta_x + M_y\delta\beta_y`), which gives
:math:`+\Omega\,\rho 2I\,\dot\theta_y` in the :math:`\theta_x` equation and
:math:`-\Omega\,\rho 2I\,\dot\theta_x` in the :math:`\theta_y` equation (for a disk:
:math:`I_d\ddot\theta_x + \Omega I_p\dot\theta_y = Q_{\theta_x}`,
:math:`I_d\ddot\theta_y - \Omega I_p\dot\theta_x = Q_{\theta_y}`). With this sign the
forward whirl (orbit in the sense of the spin) stiffens with speed and the backward whirl
softens. An assembled shaft (:func:`assemble`) uses the same layout over all its nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from autobalancer.errors import ParameterError

__all__ = [
    "BeamElement",
    "ShaftMatrices",
    "assemble",
    "element_matrices",
    "gyroscopic_8",
    "shear_coefficient",
    "two_plane",
]


@dataclass(frozen=True)
class BeamElement:
    r"""The 4 × 4 matrices of one element over :math:`(w_1, \theta_1, w_2, \theta_2)`, SI.

    Attributes
    ----------
    stiffness : bending (and shear) stiffness :math:`K`, N/m, N, N m.
    mass : consistent mass :math:`M` (translation and, if asked for, rotary inertia),
        kg, kg m, kg m².
    gyroscopic : the block :math:`G` (kg, kg m, kg m²) coupling the two planes,
        :math:`G_8 = [[0, G], [-G, 0]]` (module docstring, :func:`gyroscopic_8`).
    shear_parameter : :math:`\phi = 12EI/(\kappa G A L^2)`, 0 for Euler-Bernoulli.
    """

    stiffness: NDArray
    mass: NDArray
    gyroscopic: NDArray
    shear_parameter: float


def element_matrices(
    E: float,
    G: float,
    rho: float,
    area: float,
    inertia: float,
    length: float,
    *,
    shear_factor: float | None = None,
    rotary_inertia: bool = True,
) -> BeamElement:
    r"""Stiffness, mass and gyroscopic matrices of a uniform shaft element.

    ``E``, ``G``: Young's and shear moduli (Pa); ``rho``: density (kg/m³, 0 for a massless
    shaft); ``area`` A (m²), ``inertia`` I (m⁴, diametral second moment of area),
    ``length`` L (m); ``shear_factor`` κ: Timoshenko element if given (e.g.
    :func:`shear_coefficient`), Euler-Bernoulli (:math:`\phi = 0`) if None;
    ``rotary_inertia=False`` drops :math:`M_R` from the mass (not from the gyroscopic
    matrix: take :math:`\Omega = 0` to drop that). With :math:`d = 1 + \phi`:

    .. math::

        K = \frac{EI}{d L^3}\begin{bmatrix}
            12 & 6L & -12 & 6L \\ 6L & (4+\phi)L^2 & -6L & (2-\phi)L^2 \\
            -12 & -6L & 12 & -6L \\ 6L & (2-\phi)L^2 & -6L & (4+\phi)L^2 \end{bmatrix},

    .. math::

        M = M_T + M_R, \qquad M_T = \frac{\rho A L}{840\,d^2}\begin{bmatrix}
            m_1 & m_2 & m_3 & m_4 \\ m_2 & m_5 & -m_4 & m_6 \\
            m_3 & -m_4 & m_1 & -m_2 \\ m_4 & m_6 & -m_2 & m_5 \end{bmatrix},

    .. math::

        m_1 = 312 + 588\phi + 280\phi^2, \quad m_2 = (44 + 77\phi + 35\phi^2)L, \quad
        m_3 = 108 + 252\phi + 140\phi^2,

    .. math::

        m_4 = -(26 + 63\phi + 35\phi^2)L, \quad m_5 = (8 + 14\phi + 7\phi^2)L^2, \quad
        m_6 = -(6 + 14\phi + 7\phi^2)L^2,

    .. math::

        M_R = \rho I R, \qquad G = \rho\,(2I)\,R, \qquad R = \frac{1}{30\,d^2 L}\begin{bmatrix}
            36 & r_1 & -36 & r_1 \\ r_1 & r_2 & -r_1 & r_3 \\
            -36 & -r_1 & 36 & -r_1 \\ r_1 & r_3 & -r_1 & r_2 \end{bmatrix},

    .. math:: r_1 = (3 - 15\phi)L, \quad r_2 = (4 + 5\phi + 10\phi^2)L^2, \quad
        r_3 = (-1 - 5\phi + 5\phi^2)L^2.

    At :math:`\phi = 0` these are the Hermite stiffness, the classical consistent mass
    :math:`\frac{\rho A L}{420}[[156, 22L, 54, -13L], \dots]` and the rotary inertia
    :math:`\frac{\rho I}{30L}[[36, 3L, -36, 3L], [3L, 4L^2, -3L, -L^2], \dots]`.
    """
    E = _checked("E", E, "Young's modulus, Pa")
    G = _checked("G", G, "shear modulus, Pa")
    rho = _checked("rho", rho, "density, kg/m³", zero_ok=True)
    A = _checked("area", area, "cross-section area, m²")
    I = _checked("inertia", inertia, "second moment of area, m⁴")  # noqa: E741
    L = _checked("length", length, "element length, m")
    if shear_factor is None:
        phi = 0.0
    else:
        phi = 12 * E * I / (_checked("shear_factor", shear_factor, "κ") * G * A * L**2)
    d = 1 + phi
    stiffness = (E * I / (d * L**3)) * np.array(
        [
            [12, 6 * L, -12, 6 * L],
            [6 * L, (4 + phi) * L**2, -6 * L, (2 - phi) * L**2],
            [-12, -6 * L, 12, -6 * L],
            [6 * L, (2 - phi) * L**2, -6 * L, (4 + phi) * L**2],
        ]
    )
    m1 = 312 + 588 * phi + 280 * phi**2
    m2 = (44 + 77 * phi + 35 * phi**2) * L
    m3 = 108 + 252 * phi + 140 * phi**2
    m4 = -(26 + 63 * phi + 35 * phi**2) * L
    m5 = (8 + 14 * phi + 7 * phi**2) * L**2
    m6 = -(6 + 14 * phi + 7 * phi**2) * L**2
    translation = (rho * A * L / (840 * d**2)) * np.array(
        [[m1, m2, m3, m4], [m2, m5, -m4, m6], [m3, -m4, m1, -m2], [m4, m6, -m2, m5]]
    )
    r1 = (3 - 15 * phi) * L
    r2 = (4 + 5 * phi + 10 * phi**2) * L**2
    r3 = (-1 - 5 * phi + 5 * phi**2) * L**2
    R = np.array([[36, r1, -36, r1], [r1, r2, -r1, r3], [-36, -r1, 36, -r1], [r1, r3, -r1, r2]]) / (
        30 * d**2 * L
    )
    mass = translation + rho * I * R if rotary_inertia else translation
    return BeamElement(
        stiffness=stiffness, mass=mass, gyroscopic=2 * rho * I * R, shear_parameter=phi
    )


def two_plane(matrix: ArrayLike) -> NDArray:
    """The same (n, n) matrix in both bending planes: ``[[A, 0], [0, A]]``, (2n, 2n).

    4 × 4 element matrices give the 8 × 8 ones, and assembled 2N × 2N ones the 4N × 4N,
    over the x-z plane's coordinates followed by the y-z plane's (module docstring).
    """
    a = np.asarray(matrix, dtype=float)
    return np.kron(np.eye(2), a)


def gyroscopic_8(element: BeamElement) -> NDArray:
    r"""The element's skew-symmetric 8 × 8 gyroscopic matrix :math:`G_8 = [[0, G], [-G, 0]]`.

    Over :math:`(x_1, \theta_{x1}, x_2, \theta_{x2}, y_1, \theta_{y1}, y_2, \theta_{y2})`,
    kg, kg m, kg m²; it enters as :math:`\Omega\,G_8\dot q` (module docstring).
    """
    return _coupled(element.gyroscopic)


@dataclass(frozen=True)
class ShaftMatrices:
    r"""Assembled matrices of a shaft over nodes ``z``, one bending plane, SI.

    The coordinates are :math:`(w_0, \theta_0, w_1, \theta_1, \dots, w_{N-1},
    \theta_{N-1})` (2N) at the nodes ``z`` (m, ascending). ``stiffness`` K, ``mass`` M
    and ``gyroscopic`` (the 2N × 2N coupling block G) are the sums of the element
    matrices (:func:`element_matrices`). Both planes: :func:`two_plane` of K and M, and
    :attr:`gyroscopic_two_plane`, over the x-z plane's 2N coordinates followed by the
    y-z plane's.
    """

    z: NDArray
    stiffness: NDArray
    mass: NDArray
    gyroscopic: NDArray

    @property
    def gyroscopic_two_plane(self) -> NDArray:
        r"""The skew 4N × 4N :math:`G_4 = [[0, G], [-G, 0]]`: :math:`M\ddot q + \Omega G_4
        \dot q + K q = f` with M, K from :func:`two_plane`."""
        return _coupled(self.gyroscopic)


def assemble(
    z: ArrayLike,
    E: ArrayLike,
    G: ArrayLike,
    rho: ArrayLike,
    radius_outer: ArrayLike,
    radius_inner: ArrayLike = 0.0,
    *,
    shear_factor: ArrayLike | None = None,
    rotary_inertia: bool = True,
) -> ShaftMatrices:
    r"""Assemble a circular (hollow) shaft over the nodes ``z`` (m, strictly ascending).

    ``E``, ``G``, ``rho``, ``radius_outer`` :math:`r_o` and ``radius_inner`` :math:`r_i`
    (Pa, Pa, kg/m³, m, m) are scalars or one value per element (N − 1), ``shear_factor``
    κ likewise (None: Euler-Bernoulli); the other arguments as in
    :func:`element_matrices`. Per element

    .. math:: A = \pi(r_o^2 - r_i^2), \qquad I = \frac{\pi}{4}(r_o^4 - r_i^4).
    """
    try:
        nodes = np.asarray(z, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"z (node positions, m) must be numbers, got {z!r}") from None
    if nodes.ndim != 1 or nodes.size < 2:
        raise ParameterError("z (node positions, m) must be a 1-D array of at least two nodes")
    if not (np.all(np.isfinite(nodes)) and np.all(np.diff(nodes) > 0)):
        raise ParameterError("z (node positions, m) must be finite and strictly ascending")
    count = nodes.size - 1
    moduli = _per_element("E", E, "Young's modulus, Pa", count)
    shear = _per_element("G", G, "shear modulus, Pa", count)
    density = _per_element("rho", rho, "density, kg/m³", count, zero_ok=True)
    ro = _per_element("radius_outer", radius_outer, "outer radius, m", count)
    ri = _per_element("radius_inner", radius_inner, "inner radius, m", count, zero_ok=True)
    if np.any(ri >= ro):
        raise ParameterError("radius_inner must be smaller than radius_outer on every element")
    kappa = None if shear_factor is None else _per_element("shear_factor", shear_factor, "κ", count)
    area = np.pi * (ro**2 - ri**2)
    inertia = np.pi * (ro**4 - ri**4) / 4
    n = 2 * nodes.size
    K, M, Gy = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for e in range(count):
        element = element_matrices(
            moduli[e],
            shear[e],
            density[e],
            area[e],
            inertia[e],
            nodes[e + 1] - nodes[e],
            shear_factor=None if kappa is None else kappa[e],
            rotary_inertia=rotary_inertia,
        )
        dofs = slice(2 * e, 2 * e + 4)
        K[dofs, dofs] += element.stiffness
        M[dofs, dofs] += element.mass
        Gy[dofs, dofs] += element.gyroscopic
    return ShaftMatrices(z=nodes, stiffness=K, mass=M, gyroscopic=Gy)


def shear_coefficient(
    E: float, G: float, radius_outer: ArrayLike, radius_inner: ArrayLike = 0.0
) -> float | NDArray:
    r"""Cowper's (1966) shear coefficient κ of a hollow circular section (dimensionless).

    With Poisson's ratio :math:`\nu = E/(2G) - 1` and :math:`m = r_i/r_o`,

    .. math:: \kappa = \frac{6(1+\nu)(1+m^2)^2}{(7+6\nu)(1+m^2)^2 + (20+12\nu)m^2},

    which is :math:`6(1+\nu)/(7+6\nu)` for a solid circle (m = 0) and
    :math:`2(1+\nu)/(4+3\nu)` for a thin tube (m → 1). Radii in m, scalars or arrays.
    """
    E = _checked("E", E, "Young's modulus, Pa")
    G = _checked("G", G, "shear modulus, Pa")
    ro = _checked("radius_outer", radius_outer, "outer radius, m")
    ri = _checked("radius_inner", radius_inner, "inner radius, m", zero_ok=True)
    if np.any(ri >= ro):
        raise ParameterError("radius_inner must be smaller than radius_outer")
    nu = E / (2 * G) - 1
    m2 = (np.asarray(ri) / ro) ** 2
    kappa = 6 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)
    return float(kappa) if np.ndim(kappa) == 0 else kappa


def _coupled(block: NDArray) -> NDArray:
    """``[[0, B], [-B, 0]]``: the gyroscopic block B coupling the two planes."""
    zero = np.zeros_like(block)
    return np.block([[zero, block], [-block, zero]])


def _checked(name: str, value: ArrayLike, what: str, *, zero_ok: bool = False) -> float | NDArray:
    """``value`` as a float (or float array), if finite and > 0 (≥ 0 with ``zero_ok``)."""
    bound = "≥ 0" if zero_ok else "> 0"
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} ({what}) must be a number {bound}, got {value!r}") from None
    ok = np.isfinite(a) & ((a >= 0) if zero_ok else (a > 0))
    if not np.all(ok):
        bad = a[~ok].flat[0] if a.ndim else a
        raise ParameterError(f"{name} ({what}) must be finite and {bound}, got {float(bad)!r}")
    return float(a) if a.ndim == 0 else a


def _per_element(
    name: str, value: ArrayLike, what: str, count: int, *, zero_ok: bool = False
) -> NDArray:
    """``value`` checked and broadcast to one entry per element (``count``)."""
    a = np.asarray(_checked(name, value, what, zero_ok=zero_ok))
    if a.ndim > 1 or a.size not in (1, count):
        raise ParameterError(
            f"{name} ({what}) must be a scalar or have one value per element ({count}), "
            f"got shape {a.shape}"
        )
    return np.broadcast_to(a, (count,))
