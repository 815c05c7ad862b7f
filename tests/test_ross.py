"""Rotors from ROSS against ROSS's own analyses (run_modal, run_campbell,
run_unbalance_response): the issue asks for 0.5 %; the two codes agree to about 1e-9 (the
same Timoshenko elements), so the tests hold them to 1e-6 (1e-4 for the unbalance response,
whose unbalance is a point mass of 0.1 g here and a massless force in ROSS: measured
3e-6).

Two rotors built in ROSS: ROSS's example rotor (``rotor_example``: six steel elements, two
disks, two bearings; its bearings made isotropic, kyy = kxx, since the rotating-frame model
needs that) and a three-disk rotor on two bearings inside its ends (stepped and hollow
sections, a point mass, damped bearings, both end disks overhung).
"""

import numpy as np
import pytest

from autobalancer.cli import main
from autobalancer.errors import ParameterError
from autobalancer.presets import load
from autobalancer.shaft.campbell_diagram import campbell
from autobalancer.shaft.forced_response import unbalance_response
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.ross import from_ross, import_ross

rs = import_ross()
STEEL = rs.Material(name="test_steel", rho=7810.0, E=211e9, G_s=81.2e9)
SPEEDS = np.linspace(50.0, 1500.0, 16)  # rad/s


def example(damping: float = 0.0, kyy: float = 1e6):
    """ROSS's example rotor on isotropic bearings (k = 1e6 N/m, c = ``damping`` N s/m)."""
    rotor = rs.rotor_example()
    bearings = [
        rs.BearingElement(n=b.n, kxx=1e6, kyy=kyy, cxx=damping) for b in rotor.bearing_elements
    ]
    return rs.Rotor(rotor.shaft_elements, rotor.disk_elements, bearings)


def three_disks(damping: float = 800.0):
    """Eight elements (0.05 m, then 0.07/0.03 m hollow, then 0.05 m), disks at nodes 0, 4
    and 8, bearings at nodes 1 and 7 (k = 3e7 N/m, c = ``damping`` N s/m)."""
    sizes = [(0.05, 0.0)] * 2 + [(0.07, 0.03)] * 4 + [(0.05, 0.0)] * 2
    shaft = [
        rs.ShaftElement(L=0.15, idl=i_d, odl=o_d, material=STEEL, n=n)
        for n, (o_d, i_d) in enumerate(sizes)
    ]
    disks = [
        rs.DiskElement.from_geometry(n=n, material=STEEL, width=0.05, i_d=0.05, o_d=o_d)
        for n, o_d in ((0, 0.25), (4, 0.35), (8, 0.25))
    ]
    bearings = [rs.BearingElement(n=n, kxx=3e7, cxx=damping) for n in (1, 7)]
    return rs.Rotor(shaft, disks, bearings)


ROTORS = {"example": example, "three-disks": three_disks}


@pytest.fixture(scope="module", params=list(ROTORS))
def rotor(request):
    return ROTORS[request.param]()


@pytest.fixture(scope="module", params=list(ROTORS))
def undamped(request):
    """The rotors without bearing damping: natural frequencies are those of the undamped
    rotor (ROSS's ``wn`` of a damped one is |λ|, which differs)."""
    return ROTORS[request.param](damping=0.0)


def _nearest(values: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The relative distance of each value to the nearest target."""
    return np.array([np.min(np.abs(targets - v)) / v for v in values])


def test_the_rotor_is_carried_over_element_by_element():
    """Sections, supports, disks; a point mass (a bearing housing, where ROSS puts them)
    becomes a disk without inertia. (ROSS's own analyses fail on a rotor with a point mass
    that no bearing links: its mass matrix is singular, so the comparisons go without.)"""
    rotor = three_disks()
    housing = rs.Rotor(
        rotor.shaft_elements,
        rotor.disk_elements,
        rotor.bearing_elements,
        point_mass_elements=[rs.PointMass(n=1, m=2.0)],
    )
    p = from_ross(housing)
    assert (p.sections, p.supports, p.disks) == (8, 2, 4)
    assert p.shaft_length == pytest.approx(1.2)
    assert p.support_z == pytest.approx((0.15, 1.05))
    assert p.shaft_inner_radius[3] == pytest.approx(0.015)
    assert p.shear_deformation == 1 and p.balancers == 0 and p.unbalances == 0
    assert p.disk_z == pytest.approx((0.0, 0.6, 1.2, 0.15))
    assert p.disk_mass[3] == 2.0 and p.disk_polar_inertia[3] == p.disk_diametral_inertia[3] == 0


def test_natural_frequencies_at_rest_are_run_modal(undamped):
    ours = natural_frequencies(from_ross(undamped))[:12]
    ross = undamped.run_modal(speed=0.0, num_modes=40).wn  # also axial and torsional modes
    assert _nearest(ours, np.asarray(ross)).max() < 1e-6


def test_the_campbell_diagram_is_run_campbell(rotor):
    ours = campbell(from_ross(rotor), SPEEDS, modes=8)
    ross = rotor.run_campbell(SPEEDS, frequencies=12)
    for k in range(SPEEDS.size):
        wd = np.asarray(ross.wd[k])
        for mode in range(8):
            i = np.argmin(np.abs(wd - ours.frequency[k, mode]))
            assert abs(wd[i] / ours.frequency[k, mode] - 1) < 1e-6
            assert ours.damping[k, mode] == pytest.approx(ross.log_dec[k, i], abs=1e-6)
            direction = ross.whirl_values[k, i]  # 0 forward, 1 backward, 0.5 mixed
            if direction in (0.0, 1.0):
                assert ours.forward[k, mode] == (direction == 0.0)


def test_the_unbalance_response_is_run_unbalance_response(rotor):
    """1e-6 kg m at the first disk: every node of ours against ROSS's x response (an
    isotropic rotor whirls on circles), amplitude and phase."""
    node = rotor.disk_elements[0].n
    z = rotor.nodes_pos[node] - rotor.nodes_pos[0]
    mass, unbalance = 1e-4, 1e-6
    p = from_ross(
        rotor, unbalances=1, unbalance_z=z, unbalance_mass=mass, unbalance_eccentricity=1e-2
    )
    assert mass * p.unbalance_eccentricity[0] == pytest.approx(unbalance)
    ours = unbalance_response(p, SPEEDS)
    ross = rotor.run_unbalance_response(node, unbalance, 0.0, frequency=SPEEDS)
    nodes = [
        int(np.argmin(np.abs(np.asarray(rotor.nodes_pos) - z))) for z in ours.stations.values()
    ]
    x = np.asarray(ross.forced_resp)[[6 * n for n in nodes]].T  # (speeds, stations)
    np.testing.assert_allclose(ours.amplitude, np.abs(x), rtol=1e-4)
    np.testing.assert_allclose(ours.phase, np.angle(x), atol=1e-4)


def test_anisotropic_and_other_unmodelled_rotors_are_refused():
    with pytest.raises(ParameterError, match="anisotropic"):
        from_ross(example(kyy=8e5))
    averaged = from_ross(example(kyy=8e5), anisotropic="average")
    assert averaged.support_stiffness == pytest.approx((9e5, 9e5))
    tapered = [rs.ShaftElement(L=0.5, idl=0, odl=0.05, odr=0.04, material=STEEL, n=0)]
    bearings = [rs.BearingElement(n=n, kxx=1e6, cxx=0) for n in (0, 1)]
    with pytest.raises(ParameterError, match="tapered"):
        from_ross(rs.Rotor(tapered, [], bearings))
    coupled = [rs.BearingElement(n=n, kxx=1e6, kxy=1e5, cxx=0) for n in (0, 1)]
    plain = [rs.ShaftElement(L=0.5, idl=0, odl=0.05, material=STEEL, n=0)]
    with pytest.raises(ParameterError, match="cross-coupled"):
        from_ross(rs.Rotor(plain, [], coupled))
    varying = [
        rs.BearingElement(n=n, kxx=[1e6, 2e6], cxx=[0, 0], frequency=[0, 1000]) for n in (0, 1)
    ]
    with pytest.raises(ParameterError, match="depends on the speed"):
        from_ross(rs.Rotor(plain, [], varying))
    at_500 = from_ross(rs.Rotor(plain, [], varying), speed=500.0)
    assert at_500.support_stiffness == pytest.approx((1.5e6, 1.5e6))
    assert at_500.omega == 500.0


def test_import_ross_writes_a_preset_that_loads_back_unchanged(tmp_path, capsys):
    """ROSS's Rotor.save -> ``autobalancer import-ross`` -> ``--preset file.toml``: the
    same parameters, so the same frequencies, as from_ross of the rotor itself."""
    saved, preset = tmp_path / "rotor.toml", tmp_path / "preset.toml"
    rotor = three_disks()
    rotor.save(str(saved))
    assert main(["import-ross", str(saved), "--out", str(preset), "--set", "omega=420"]) == 0
    loaded = load(str(preset))
    assert loaded.model == "flexible-shaft"
    assert loaded.params == from_ross(rotor, omega=420.0)
    capsys.readouterr()
    assert main(["frequencies", "--preset", str(preset), "--json"]) == 0
    assert str(round(natural_frequencies(loaded.params)[0], 6))[:8] in capsys.readouterr().out


def test_a_file_that_is_not_a_ross_rotor_says_so(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("this is not = = toml\n")
    assert main(["import-ross", str(bad), "--out", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml is not a rotor saved by ROSS" in err and err.count("\n") == 1
    assert main(["import-ross", str(tmp_path / "missing.toml"), "--out", "x.toml"]) == 2
    assert "no ROSS rotor file" in capsys.readouterr().err


def test_balancers_added_to_a_ross_rotor_balance_it():
    """Two balancers on the disks of ROSS's example rotor (damped bearings) and an
    unbalance between them, at 600 rad/s (between its second and third critical speeds;
    the preset ross-example): the balanced state is stable, stills the balancer planes
    (the balls cancel the whirl there: under 1e-3 of the whirl without balls) and leaves
    the supports whirling less than without balls (measured: 15.1 against 21.4 µm)."""
    from autobalancer.shaft.equilibria import find_equilibria

    p = from_ross(
        example(damping=500.0),
        speed=600.0,
        balancers=2,
        balancer_z=(0.5, 1.0),
        balancer_mass=2.0,
        balancer_radius=0.1,
        balancer_eccentricity=0.0,
        race_radius=0.08,
        ball_mass=0.05,
        ball_damping=0.05,
        unbalances=1,
        unbalance_z=0.75,
        unbalance_mass=0.01,
        unbalance_eccentricity=0.05,
    )
    assert load("ross-example").params == p  # the shipped preset is this rotor
    balanced = next(e for e in find_equilibria(p).equilibria if e.kind == "balanced")
    without = dict(zip(p.stations(), unbalance_response(p, [600.0]).amplitude[0], strict=True))
    assert balanced.stable
    for name in ("rb1", "rb2"):
        assert balanced.amplitudes[name] < 1e-3 * without[name]
    for name in ("rs1", "rs2"):
        assert balanced.amplitudes[name] < 0.8 * without[name]
