"""What keeps a map update light for a class of sessions (issue 17): the viscous equilibria
in one batch (the same numbers), results reused where an input does not change them, only
the changed layers sent, every change of a new map in one message, and a first page that
adds its lower parts once loaded (a real server on loopback, the load benchmark's protocol
client)."""

from __future__ import annotations

import asyncio
import json
import sys
from pathlib import Path

import numpy as np
import param
import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))

from browser import free_port, start_server
from load import Client, speed_input

from autobalancer.app.cache import cached_equilibria, cached_map
from autobalancer.app.friction_section import FrictionSection
from autobalancer.friction.equilibrium_set import whirl
from autobalancer.friction.model import BalancerModel
from autobalancer.friction.viscous import (
    _balanced_angles,
    _static_force,
    _unbalanced_angles,
    jacobian,
    viscous_equilibria,
)
from autobalancer.presets import load

GRID = 64


@pytest.fixture(scope="module")
def params():
    return load("cd-drive").params


def one_at_a_time(params) -> list[tuple]:
    """The viscous equilibria evaluated one by one, as before the batch: (kind, beta, x, y,
    eigenvalues, residual) each."""
    model = BalancerModel(params)
    found = []
    for kind, angle_sets in (
        ("balanced", _balanced_angles(params)),
        ("unbalanced", _unbalanced_angles(params)),
    ):
        for angles in angle_sets:
            beta = np.mod(np.asarray(angles), 2 * np.pi)
            z = 0j if kind == "balanced" else complex(whirl(params, beta))
            if not (np.all(np.isfinite(beta)) and np.isfinite(z)):
                continue
            state = np.concatenate([[z.real, z.imag], beta, np.zeros(model.ndof)])
            residual = float(np.max(np.abs(_static_force(model, state))))
            eig = np.linalg.eigvals(jacobian(model, state, params.omega))
            found.append((kind, tuple(float(b) for b in beta), z.real, z.imag, eig, residual))
    return found


@pytest.mark.parametrize("balls", [1, 2, 3])
def test_the_batched_viscous_equilibria_are_those_evaluated_one_at_a_time(params, balls):
    rng = np.random.default_rng(balls)
    for _ in range(20):
        case = params.replace(
            balls=balls,
            ball_mass=tuple(float(m) for m in rng.uniform(0.5e-4, 3e-4, balls)),
            ball_diameter=1e-3,
            ball_inertia_factor=0.4,
            mu=2e-3,
            ball_damping=tuple(float(c) for c in rng.uniform(0, 1e-4, balls)),
            omega=float(rng.uniform(10, 2000)),
            support_damping=float(rng.uniform(0, 30)),
        )
        batched = viscous_equilibria(case)
        alone = one_at_a_time(case)
        assert len(batched) == len(alone)
        for e, (kind, beta, x, y, eig, residual) in zip(batched, alone, strict=True):
            assert (e.kind, e.beta, e.x, e.y, e.residual) == (kind, beta, x, y, residual)
            assert np.array_equal(e.eigenvalues, eig)  # bit for bit


def test_results_are_reused_where_an_input_does_not_change_them(params):
    # The viscous variant has no dry friction; the map (Eq. 7) has no viscous drag.
    assert cached_equilibria(params.replace(mu=0.004)) is cached_equilibria(params)
    assert cached_map(params.replace(ball_damping=3e-5), GRID) is cached_map(params, GRID)
    assert cached_map(params.replace(mu=0.004), GRID) is not cached_map(params, GRID)
    assert cached_equilibria(params.replace(ball_damping=3e-5)) is not cached_equilibria(params)
    fresh = viscous_equilibria(params.replace(mu=0.004))
    for e, f in zip(cached_equilibria(params.replace(mu=0.004)), fresh, strict=True):
        assert e.beta == f.beta and np.array_equal(e.eigenvalues, f.eigenvalues)


def test_the_live_map_sends_only_the_layers_that_changed(params):
    section = FrictionSection(grid=GRID)
    plot = section.plot
    layers = dict(plot.frame.layers)

    def enter(name: str, value: float) -> set[str]:
        """The layers given new data (a layer kept is not sent to the browser again)."""
        widget = section.sliders[name]
        with param.edit_constant(widget):
            widget.param.update(value=value, value_throttled=value)
        new = plot.frame.layers
        changed = {n for n in new if new[n] is not layers[n]}
        layers.update(new)
        return changed

    # a new c: the same map, new equilibria; a new μ: a new map, the same equilibria
    assert enter("ball_damping", 3e-5) == {"Stable_equilibria", "Unstable_equilibria"}
    assert enter("mu", 0.004) == {"Amplitude", "No_balancer"}
    assert plot.bokeh.title.text.endswith("μ = 0.004")
    assert enter("mu", 0.004) == set()  # the same value again: nothing sent
    assert enter("omega", 300.0) == {
        "Amplitude",
        "No_balancer",
        "Stable_equilibria",
        "Unstable_equilibria",
    }
    assert plot.bokeh.title.text.startswith("Equilibrium set at Ω = 300 rad/s")
    image = plot.source("Amplitude").data["image"][0]
    assert np.array_equal(image, layers["Amplitude"]["z"], equal_nan=True)


@pytest.fixture(scope="module")
def server():
    port = free_port()
    proc = start_server(port)
    try:
        yield port
    finally:
        proc.terminate()
        proc.wait(timeout=30)


async def messages(client: Client, seconds: float) -> list[tuple[dict, dict]]:
    """The messages the server sends ``client`` within ``seconds`` (header, content)."""
    found = []
    try:
        while True:
            found.append(await asyncio.wait_for(client.receive(), seconds))
    except TimeoutError:
        return found


def test_a_new_map_and_its_summary_reach_the_page_in_one_message(server):
    async def run() -> list[tuple[dict, dict]]:
        client = await Client.open(server)
        omega = speed_input(await client.document())
        await messages(client, 3.0)  # the parts the page adds once loaded
        for attr in ("value", "value_throttled"):
            event = {"kind": "ModelChanged", "model": {"id": omega}, "attr": attr, "new": 250.5}
            await client.send("PATCH-DOC", {"events": [event]})
        received = await messages(client, 3.0)
        client.socket.close()
        return received

    patches = [
        content for header, content in asyncio.run(run()) if header["msgtype"] == "PATCH-DOC"
    ]
    with_map = [
        c
        for c in patches
        if any(
            str(e.get("new", "")).startswith("Equilibrium set at Ω = 250.5") for e in c["events"]
        )
    ]
    assert len(with_map) == 1, patches
    (events,) = [c["events"] for c in with_map]
    kinds = [(e["kind"], e.get("attr")) for e in events]
    # the image, the contour and the equilibria, the colour range, the title and the summary
    assert kinds.count(("ColumnDataChanged", "data")) == 4, kinds
    assert ("ModelChanged", "html") in kinds and ("ModelChanged", "low") in kinds
    others = [e for c in patches if c not in with_map for e in c["events"]]
    # besides, at most the slider following the typed value
    assert all(e["kind"] == "ModelChanged" and e["attr"] == "value" for e in others), others


def test_the_first_page_adds_its_lower_parts_once_loaded(server):
    async def run() -> tuple[dict, list[tuple[dict, dict]]]:
        client = await Client.open(server)
        document = await client.document()
        received = await messages(client, 3.0)
        client.socket.close()
        return document, received

    document, received = asyncio.run(run())
    first = json.dumps(document, ensure_ascii=False)
    later = json.dumps([content for _header, content in received], ensure_ascii=False)
    assert "Equilibrium set at Ω" in first and "Simulate stick-slip" not in first
    for label in ("Simulate stick-slip", "Compare start-ups", "Map where the balls rest"):
        assert label in later
