r"""Rotors from ROSS (``ross-rotordynamics``, the optional extra ``[ross]``).

:func:`from_ross` turns a ROSS ``Rotor`` into :class:`~.params.ShaftParams`, to which ball
balancers and unbalances are then added; :func:`load_ross` reads a rotor saved by ROSS's
``Rotor.save``. What is carried over, element by element:

* **Shaft elements** (``ShaftElement``): one shaft section each, at the element's left
  node, with its outer and inner diameter, Young's modulus :math:`E`, shear modulus
  :math:`G` and density :math:`\rho`, and one beam element per section, so that the
  nodes are ROSS's. Timoshenko elements with Cowper's shear coefficient (ROSS's default,
  ``shear_effects=True``, ``shear_method_calc="cowper"``) become
  ``shear_deformation = 1``; Euler-Bernoulli elements (``shear_effects=False``) 0.
* **Disks** (``DiskElement``): mass :math:`m`, polar :math:`I_p` and diametral
  :math:`I_d` moments of inertia at the disk's node. **Point masses** (``PointMass``):
  disks without inertia.
* **Bearings and seals** (``BearingElement`` and its kinds): a support at the bearing's
  node with the stiffness :math:`k_{xx}` (N/m), damping :math:`c_{xx}` (N s/m) and
  mass :math:`m_{xx}` (kg) of its coefficients; coefficients that depend on the speed
  are evaluated at the operating speed ``speed`` (ROSS's interpolation over its
  ``frequency`` list).

The model of this package is written in the frame turning with the shaft, which needs an
axisymmetric rotor. So what ROSS can describe beyond that is refused with a message saying
which element and why: anisotropic bearings (:math:`k_{xx} \ne k_{yy}`, unless
``anisotropic="average"``, which takes :math:`(k_{xx} + k_{yy})/2` and
:math:`(c_{xx} + c_{yy})/2` and changes the rotor: say so where you use it), cross-coupled
coefficients (:math:`k_{xy}`, :math:`c_{xy}`), bearings linked to a support structure
(``n_link``), tapered, axially loaded or twisted shaft elements, elements without rotary
inertia or gyroscopic coupling, and shear coefficients other than Cowper's. Positions
are measured from the rotor's first node. docs/rotor-files.md shows the round trip and the
comparison with ROSS's own analyses.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from autobalancer.errors import ParameterError
from autobalancer.shaft.params import ShaftParams

__all__ = ["ANISOTROPIC", "from_ross", "import_ross", "load_ross"]

#: What :func:`from_ross` does with a bearing whose x and y coefficients differ.
ANISOTROPIC = ("refuse", "average")

#: Relative difference below which two coefficients count as equal.
_SAME = 1e-9


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence stdout and warnings, also what compiled libraries write to file
    descriptor 1 (ROSS's thermodynamics dependency prints a page about an optional library
    when it is loaded)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def import_ross() -> Any:
    """The ``ross`` module, imported quietly (:func:`_quiet`); a clear error if the extra
    is not installed."""
    try:
        with _quiet():
            import ross
    except ImportError:
        raise ParameterError(
            "reading ROSS rotors needs ROSS: pip install -e '.[ross]' "
            "(ross-rotordynamics 2.3 with plotly < 6)"
        ) from None
    return ross


def load_ross(path: str | Path) -> Any:
    """The ROSS ``Rotor`` saved at ``path`` by ``Rotor.save`` (a TOML file)."""
    file = Path(path)
    if not file.is_file():
        raise ParameterError(f"no ROSS rotor file at {str(file)[:200]!r}")
    ross = import_ross()
    try:
        with _quiet():
            return ross.Rotor.load(str(file))
    except Exception as exc:  # ROSS raises whatever its parser meets
        first = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise ParameterError(f"{file.name} is not a rotor saved by ROSS: {first}") from None


def from_ross(
    rotor: Any,
    *,
    speed: float | None = None,
    anisotropic: str = "refuse",
    **overrides: Any,
) -> ShaftParams:
    """The parameters of the ROSS rotor ``rotor`` (module docstring) at the operating speed
    ``speed`` (rad/s; needed where a bearing's coefficients depend on the speed, else the
    default ω), without balancers and unbalances unless ``overrides`` (parameters of
    :class:`~.params.ShaftParams`, positions from the rotor's first node) add them."""
    if anisotropic not in ANISOTROPIC:
        raise ParameterError(f"anisotropic must be one of {', '.join(ANISOTROPIC)}")
    nodes = [float(z) for z in rotor.nodes_pos]
    origin = nodes[0]
    values: dict[str, Any] = {"balancers": 0, "unbalances": 0} | _shaft(rotor, nodes)
    values |= _disks(rotor, nodes) | _supports(rotor, nodes, speed, anisotropic)
    if speed is not None:
        values["omega"] = speed
    values |= overrides
    values["shaft_length"] = nodes[-1] - origin
    return ShaftParams().replace(**values)


def _shaft(rotor: Any, nodes: list[float]) -> dict[str, Any]:
    elements = sorted(rotor.shaft_elements, key=lambda e: e.n)
    if [e.n for e in elements] != list(range(len(nodes) - 1)):
        raise ParameterError(
            "the ROSS rotor must have exactly one shaft element between each pair of "
            "neighbouring nodes (layered or missing elements are not modelled)"
        )
    shear = {bool(e.shear_effects) for e in elements}
    if len(shear) > 1:
        raise ParameterError("the ROSS rotor mixes elements with and without shear effects")
    for e in elements:
        where = f"shaft element {e.n} ({e.tag})"
        if not (_same(e.odl, e.odr) and _same(e.idl, e.idr)):
            raise ParameterError(f"{where} is tapered: split it into uniform elements")
        if _nonzero(getattr(e, "axial_force", 0)) or _nonzero(getattr(e, "torque", 0)):
            raise ParameterError(f"{where} carries an axial force or a torque (not modelled)")
        if not (e.rotary_inertia and e.gyroscopic):
            raise ParameterError(
                f"{where} has no rotary inertia or no gyroscopic coupling (always modelled here)"
            )
        if e.shear_effects and e.shear_method_calc != "cowper":
            raise ParameterError(
                f"{where} uses the shear coefficient {e.shear_method_calc!r}; only "
                "Cowper's ('cowper', ROSS's default) is modelled"
            )
    origin = nodes[0]
    return {
        "sections": len(elements),
        "section_z": [nodes[e.n] - origin for e in elements],
        "shaft_radius": [e.odl / 2 for e in elements],
        "shaft_inner_radius": [e.idl / 2 for e in elements],
        "youngs_modulus": [e.material.E for e in elements],
        "shear_modulus": [e.material.G_s for e in elements],
        "shaft_density": [e.material.rho for e in elements],
        "shear_deformation": int(shear.pop()) if shear else 0,
        "shaft_elements": 1,
    }


def _disks(rotor: Any, nodes: list[float]) -> dict[str, Any]:
    rows = [(d.n, d.m, d.Ip, d.Id) for d in rotor.disk_elements]
    for p in getattr(rotor, "point_mass_elements", ()):
        if not _same(p.mx, p.my):
            raise ParameterError(f"point mass {p.tag} has different masses in x and y")
        rows.append((p.n, p.mx, 0.0, 0.0))
    if not rows:
        return {"disks": 0}
    return {
        "disks": len(rows),
        "disk_z": [nodes[n] - nodes[0] for n, *_ in rows],
        "disk_mass": [m for _, m, _, _ in rows],
        "disk_polar_inertia": [Ip for *_, Ip, _ in rows],
        "disk_diametral_inertia": [Id for *_, Id in rows],
    }


def _supports(rotor: Any, nodes: list[float], speed: float | None, anisotropic: str):
    rows = []
    for b in rotor.bearing_elements:
        where = f"bearing {b.tag} at node {b.n}"
        if getattr(b, "n_link", None) is not None:
            raise ParameterError(f"{where} is linked to a support structure (not modelled)")
        k = {c: _coefficient(b, c, speed, where) for c in ("kxx", "kyy", "kxy", "kyx")}
        c = {c: _coefficient(b, c, speed, where) for c in ("cxx", "cyy", "cxy", "cyx")}
        m = {c: _coefficient(b, c, speed, where) for c in ("mxx", "myy", "mxy", "myx")}
        if any(_nonzero(v) for v in (k["kxy"], k["kyx"], c["cxy"], c["cyx"], m["mxy"], m["myx"])):
            raise ParameterError(f"{where} has cross-coupled coefficients (not modelled)")
        pairs = ((k["kxx"], k["kyy"]), (c["cxx"], c["cyy"]), (m["mxx"], m["myy"]))
        if anisotropic == "refuse" and not all(_same(x, y) for x, y in pairs):
            raise ParameterError(
                f"{where} is anisotropic (kxx = {k['kxx']:g}, kyy = {k['kyy']:g} N/m): the "
                "rotating-frame model needs kxx = kyy and cxx = cyy; anisotropic='average' "
                "(--average-anisotropic) takes their means"
            )
        rows.append((b.n, *((x + y) / 2 for x, y in pairs)))
    return {
        "supports": len(rows),
        "support_z": [nodes[n] - nodes[0] for n, *_ in rows],
        "support_stiffness": [k for _, k, _, _ in rows],
        "support_damping": [c for *_, c, _ in rows],
        "support_mass": [m for *_, m in rows],
    }


def _coefficient(bearing: Any, name: str, speed: float | None, where: str) -> float:
    """A bearing coefficient, at ``speed`` (rad/s) if it depends on the speed."""
    raw = getattr(bearing, name, None)
    values = [0.0] if raw is None else [float(v) for v in np.atleast_1d(raw)]
    if all(_same(v, values[0]) for v in values):
        return values[0]
    if speed is None:
        raise ParameterError(
            f"{where}: {name} depends on the speed; give the operating speed (--speed)"
        )
    return float(getattr(bearing, f"{name}_interpolated")(speed))


def _same(a: float, b: float) -> bool:
    return math.isclose(float(a), float(b), rel_tol=_SAME, abs_tol=0.0)


def _nonzero(value: Any) -> bool:
    """True unless ``value`` (a number or numbers) is all zeros."""
    return bool(np.any(np.asarray(value, dtype=float) != 0.0))
