"""Headless export (autobalancer.export, `autobalancer export` and `autobalancer figures`)."""

from __future__ import annotations

import csv
import dataclasses
import functools
import html
import json
import re
import shutil
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from autobalancer.cli import main
from autobalancer.export import FIGURES

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: Small grids per figure (figure options through --set), the CSV header, the axis label
#: text the SVG must contain, and the column whose range must equal the requested range.
CASES = {
    "equilibrium-set": (
        ["grid=24"],
        ["beta1", "beta2", "in_set", "amplitude"],
        "ball 1 from the unbalance (deg)",
        None,
    ),
    "set-vs-omega": (
        ["omega_range=150:250:5", "grid=16"],
        ["omega", "fraction_in_set", "fraction_worse_than_without"],
        "drive speed (rad/s)",
        ("omega", 150.0, 250.0),
    ),
    "set-vs-mu": (
        ["mu_range=1e-4:4e-3:5", "grid=16"],
        ["mu", "fraction_in_set", "fraction_worse_than_without"],
        "Coulomb friction coefficient",
        ("mu", 1e-4, 4e-3),
    ),
    "resting-points": (
        ["runs=3", "t_max=0.5", "grid=16"],
        ["beta1", "beta2", "amplitude", "settled", "settle_time", "rolling", "speed1", "speed2"],
        "ball 2 from the unbalance (deg)",
        None,
    ),
    "campbell": (
        ["omega_range=20:320:7", "modes=4"],
        ["omega", "mode", "frequency", "whirl", "log_decrement"],
        "natural frequency (rad/s)",
        ("omega", 20.0, 320.0),
    ),
    "unbalance-response": (
        ["omega_range=20:320:7"],
        "omega rs1 rs2 rb1 rb2 rim1".split()
        + [f"{k}_phase" for k in ("rs1", "rs2", "rb1", "rb2", "rim1")],
        "whirl radius (mm)",
        ("omega", 20.0, 320.0),
    ),
    "mode-shapes": (
        ["modes=3"],
        ["z", "mode1", "mode2", "mode3"],
        "z, position along the shaft (m)",
        ("z", 0.0, 2.0),
    ),
    "deflected-shape": (
        [],
        ["z", "whirl", "whirl_without"],
        "whirl radius (mm)",
        ("z", 0.0, 2.0),
    ),
    "shaft-friction-set": (
        ["grid=16", "mu=0.05"],
        ["beta1", "beta2", "in_set", "target"],
        "β₁, ball 1 from the unbalance (deg)",
        ("beta1", 0.0, 2 * 3.141592653589793 * 15 / 16),
    ),
    "shaft-placement": (
        ["grid=5", "cases=1"],
        ["z_b1", "z_b2", "worst", "expected", "status", "max_growth"],
        "z_b1, position of balancer 1 (m)",
        ("z_b1", 2 / 6, 10 / 6),
    ),
    "friction-basins": (
        ["grid=6", "t_max=2.0"],
        "beta1_start beta2_start beta1 beta2 amplitude settled settle_time rolling".split()
        + "in_set start_in_set class".split(),
        "β₁(0), ball 1 at the start (deg)",
        None,
    ),
    "stick-slip": (
        ["seed=2", "t_max=0.2"],
        ["t", "x", "y", "beta1", "beta2", "stick1", "stick2", "omega"],
        "β, ball angle from the unbalance (deg)",
        ("t", 0.0, 0.2),
    ),
    "startup": (
        ["runs=2", "spin_up=0.2", "dwell=0.1", "final_ramp=0.1", "settle_after=0.1"],
        ["strategy", "run", "beta1", "beta2", "amplitude", "settled"],
        "drive speed (rad/s)",
        ("run", 1.0, 2.0),
    ),
    "shaft-stability": (
        ["omega_range=20:300:8"],
        ["omega", "max_real_eigenvalue", "stable"],
        "max Re λ (1/s)",
        ("omega", 20.0, 300.0),
    ),
    "shaft-stability-map": (
        ["omega_range=20:300:5", "damping_range=0:10:4"],
        ["omega", "ball_damping", "max_real_eigenvalue", "stable"],
        "ball drag (N m s)",
        ("ball_damping", 0.0, 10.0),
    ),
    "shaft-response": (
        ["t_end=0.05"],
        "t rs1 rs2 rb1 rb2 rim1 rs1_free rs2_free rb1_free rb2_free rim1_free".split()
        + "phi11 phi12 phi21 phi22".split()
        + [
            f"{k}{s}_{e}"
            for s in ("", "_free")
            for k in ("rs1", "rs2", "rb1", "rb2", "rim1")
            for e in ("min", "max")
        ],
        "whirl radius (mm)",
        ("t", 0.0, 0.05),
    ),
}


@pytest.fixture(scope="module", autouse=True)
def build_each_figure_once():
    """Each figure's data (and HoloViews object) once per parameters and options in this
    module: exporting it as PNG, SVG and HTML, each through the CLI, computed it three
    times (the start-up runs, stick-slip runs and shaft responses are seconds each). The
    CLI, the rendering to each format and the CSV still run for every export."""
    with pytest.MonkeyPatch.context() as mp:
        for name, spec in FIGURES.items():
            mp.setitem(FIGURES, name, dataclasses.replace(spec, build=functools.cache(spec.build)))
        yield


FIGURES_TEST = "test_figures_writes_index_with_every_png"


@pytest.fixture(scope="module", autouse=True)
def papers(request, tmp_path_factory):
    """``autobalancer figures --quick --json`` in a process of its own, started with the
    module (when its test is selected) and checked by that test: the minute it takes
    (mostly matplotlib drawing the layouts) runs alongside the module's other tests."""
    if not any(item.name == FIGURES_TEST for item in request.session.items):
        yield None
        return
    out_dir = tmp_path_factory.mktemp("figures") / "papers"
    argv = ["figures", "--out", str(out_dir), "--quick", "--json"]
    log = out_dir.with_name("stderr.txt")  # a file: a full pipe would stall the process
    with (
        log.open("w") as err,
        subprocess.Popen(
            [sys.executable, "-m", "autobalancer.cli", *argv],
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        ) as proc,
    ):
        try:
            yield out_dir, proc, log
        finally:
            if proc.poll() is None:  # its test did not run to the end
                proc.kill()


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # an argument argparse refuses
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def export_json(capsys, name: str, fmt: str, path: Path, sets: list[str]) -> dict:
    argv = ["export", "--figure", name, "--format", fmt, "--out", str(path), "--json"]
    for s in sets:
        argv += ["--set", s]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    return json.loads(out)


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_every_figure_has_a_case():
    assert set(CASES) == set(FIGURES)
    for spec in FIGURES.values():
        assert spec.caption


@pytest.mark.parametrize("name", list(CASES))
def test_export_png_svg_html_and_csv(name, tmp_path, capsys):
    sets, header, axis_label, span = CASES[name]

    png = export_json(capsys, name, "png", tmp_path / f"{name}.png", sets)
    width, height = png_size(tmp_path / f"{name}.png")
    assert 300 <= width <= 3000 and 250 <= height <= 3000
    title = png["title"]
    assert title and png["csv"] == str(tmp_path / f"{name}.csv")

    export_json(capsys, name, "svg", tmp_path / f"{name}.svg", sets)
    root = ET.parse(tmp_path / f"{name}.svg").getroot()
    assert root.tag.endswith("svg")
    text = " ".join(root.itertext())
    assert axis_label in text
    assert " ".join(title.split()) in " ".join(text.split())  # a long title wraps

    export_json(capsys, name, "html", tmp_path / f"{name}.html", sets)
    page = (tmp_path / f"{name}.html").read_text(encoding="utf-8")
    assert "Bokeh.embed.embed_items" in page and 'type="application/json"' in page
    assert f"<title>{html.escape(title, quote=False)}</title>" in page

    with open(tmp_path / f"{name}.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == header
    assert len(rows) > 2 and all(len(r) == len(header) for r in rows)
    if span is not None:
        column, low, high = span
        values = [float(r[header.index(column)]) for r in rows[1:]]
        assert min(values) == pytest.approx(low) and max(values) == pytest.approx(high)


def test_shaft_response_export_shows_both_runs_and_the_target_function(tmp_path, capsys):
    out = export_json(capsys, "shaft-response", "svg", tmp_path / "r.svg", ["t_end=0.05"])
    assert "t = 0.05 s" in out["title"] and "mm² with balls" in out["title"]
    text = " ".join(ET.parse(tmp_path / "r.svg").getroot().itertext())
    for label in ("rs1 with balls", "rim1 without balls", "φ11", "φ22", "φ, ball angle (deg)"):
        assert label in text
    with open(tmp_path / "r.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 251  # t = 0, 0.2 ms, ..., 50 ms
    assert all(float(r["rb1_min"]) <= float(r["rb1"]) <= float(r["rb1_max"]) for r in rows)
    start = rows[0]
    assert float(start["rs1"]) == pytest.approx(1e-8) and float(start["rs1_free"]) == pytest.approx(
        1e-8
    )
    assert float(start["phi12"]) == pytest.approx(3.141592654)
    # The balls change the response: with and without differ once they have moved.
    assert float(rows[-1]["rim1"]) != pytest.approx(float(rows[-1]["rim1_free"]), rel=1e-6)


def test_preset_parameters_reach_the_figure(tmp_path, capsys):
    out = export_json(
        capsys,
        "equilibrium-set",
        "svg",
        tmp_path / "set.svg",
        ["grid=16", "mu=3.5e-3", "omega=200"],
    )
    assert "Ω = 200 rad/s, μ = 0.0035" in out["title"]


def test_export_list(capsys):
    code, out, err = run(capsys, "export", "--list")
    assert code == 0 and err == ""
    assert out.split() == list(FIGURES)
    code, out, _ = run(capsys, "export", "--list", "--json")
    listed = json.loads(out)["figures"]
    assert [f["name"] for f in listed] == list(FIGURES)
    assert all(f["caption"] for f in listed)
    required = {"equilibrium-set", "set-vs-omega", "set-vs-mu", "shaft-stability"}
    assert required | {"shaft-stability-map"} <= set(FIGURES)


@pytest.mark.parametrize(
    "argv",
    [
        ["--figure", "no-such-figure", "--format", "png"],
        ["--figure", "shaft-stability", "--format", "pdf"],
        ["--figure", "shaft-stability", "--format", "png", "--set", "omega_range=1:2"],
        ["--figure", "shaft-stability", "--format", "png", "--set", "no_such_parameter=1"],
        ["--figure", "shaft-stability", "--format", "png", "--set", "omega_range=-5:300:4"],
        ["--figure", "shaft-stability", "--format", "png", "--preset", "cd-drive"],
        ["--figure", "equilibrium-set", "--format", "png", "--set", "grid=1"],
        ["--figure", "shaft-stability", "--format", "png", "--set", "omega"],
        ["--format", "png"],
    ],
)
def test_bad_input_exits_2_with_one_line(argv, tmp_path, capsys):
    code, out, err = run(capsys, "export", *argv, "--out", str(tmp_path / "f.png"))
    assert code == 2
    assert out == ""
    assert err.startswith("autobalancer: error:") and err.count("\n") == 1
    assert "Traceback" not in err


def test_unwritable_path_exits_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    target = blocker / "sub" / "f.png"  # a folder cannot be made under a file
    code, _, err = run(
        capsys, "export", "--figure", "shaft-stability", "--out", str(target), "--set",
        "omega_range=20:300:4",
    )  # fmt: skip
    assert code == 2 and err.count("\n") == 1 and "cannot write" in err
    code, _, err = run(capsys, "figures", "--out", str(blocker / "papers"), "--quick")
    assert code == 2 and err.count("\n") == 1


def test_figures_writes_index_with_every_png(papers):
    out_dir, proc, log = papers
    out, _ = proc.communicate(timeout=900)
    assert proc.returncode == 0, log.read_text()[-3000:]
    result = json.loads(out)
    index = (out_dir / "index.html").read_text(encoding="utf-8")
    pngs = sorted(p.name for p in out_dir.glob("*.png"))
    linked = sorted(re.findall(r'<img src="([^"]+\.png)"', index))
    assert pngs == linked
    for stem in ("paper001-fig09", "paper001-fig11", "paper001-fig12", "paper001-fig16"):
        assert f"{stem}.png" in pngs
    assert {"paper000-fig05a.png", "paper000-fig05b.png"} <= set(pngs)
    for png in pngs:
        stem = png.removesuffix(".png")
        png_size(out_dir / png)
        assert (out_dir / f"{stem}.svg").is_file() and (out_dir / f"{stem}.csv").is_file()
        assert f'href="{stem}.svg"' in index and f'href="{stem}.csv"' in index
    assert result["not_generated"] == ["Paper 001, Fig. 14"]  # measurements, not a model
    assert "Paper 001, Fig. 14: not generated" in index
    for n in range(6, 11):  # the shaft's time responses, 2 s in the quick run
        stem = f"paper000-fig{n:02d}"
        assert f"{stem}.png" in pngs and f"Paper 000, Fig. {n}" in index
        svg = " ".join(ET.parse(out_dir / f"{stem}.svg").getroot().itertext())
        assert ("φ, ball angle (deg)" if n == 8 else "whirl radius (mm)") in svg
        with open(out_dir / f"{stem}.csv", newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        assert float(rows[-1]["t"]) == pytest.approx(2.0) and "rb1_max" in rows[0]
    assert "(a) zb1 = 0.2 m, zb2 = 1.8 m" in " ".join(
        ET.parse(out_dir / "paper000-fig09.svg").getroot().itertext()
    )
    with open(out_dir / "paper001-fig11.csv", newline="", encoding="utf-8") as fh:
        header = next(csv.reader(fh))
    assert header == ["mu", "beta1", "beta2", "in_set", "amplitude"]
    # The captions state the quick run's values, which its data show.
    with open(out_dir / "paper001-fig13.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    times = [float(r["settle_time"]) for r in rows if r["settled"] == "1"]
    assert len(rows) == 8 and all(t <= 1.0 for t in times)
    assert "Resting points of 8 stick-slip runs (each until its balls rest, at most 1 s;" in index
    assert "runs still moving at 1 s are not drawn" in index
    assert (
        "from the initial state of Table 2, 2 s;" in index
        and "(the unbalance plane), 2 s each" in index
    )
    assert " 20 s" not in index and "64 " not in index and " 6 s" not in index


def test_full_captions_state_the_papers_values():
    """Without --quick the captions give the papers' 64 runs of at most 6 s and 20 s."""
    from autobalancer.export import paper_figures

    captions = {f.stem: f.caption for f in paper_figures(quick=False)}
    assert "of 64 stick-slip runs" in captions["paper001-fig13"]
    assert "at most 6 s;" in captions["paper001-fig13"]
    assert "Table 2, 20 s;" in captions["paper000-fig06"]
    assert "20 s each" in captions["paper000-fig09"]


def test_shaft_figures_of_a_machine_of_ones_own_span_its_speeds(tmp_path):
    """The default speeds follow the rotor (presets.shaft_speeds): ross-example runs at
    600 rad/s, so its diagrams reach 1200 rad/s; paper 000's keep 10 to 330 rad/s; an
    explicit omega_range wins."""
    from autobalancer.export import export
    from autobalancer.presets import load, shaft_speeds

    assert shaft_speeds(300.0) == (10.0, 330.0, 161) and shaft_speeds(600.0)[1] == 1200.0
    ross = load("ross-example").params
    for name, count in (("campbell", 161), ("shaft-stability-map", 41)):
        written = export(name, "svg", tmp_path / f"{name}.svg", params=ross)
        with open(written["csv"], encoding="utf-8") as rows:
            omega = {float(row["omega"]) for row in csv.DictReader(rows)}
        assert (min(omega), max(omega), len(omega)) == (10.0, 1200.0, count)
    written = export(
        "unbalance-response",
        "svg",
        tmp_path / "u.svg",
        params=ross,
        options={"omega_range": (20.0, 40.0, 3)},
    )
    with open(written["csv"], encoding="utf-8") as rows:
        assert [float(row["omega"]) for row in csv.DictReader(rows)] == [20.0, 30.0, 40.0]


# -- size and resolution (issue 14) ----------------------------------------------------------

#: A cheap figure, its size at 100 dpi (figures.stability_figure: 720 x 420 px).
STABILITY = ["--figure", "shaft-stability", "--set", "omega_range=20:300:8"]


@pytest.mark.parametrize(
    ("size", "expected"),
    [
        ([], (720, 420)),
        (["--dpi", "300"], (2160, 1260)),
        (["--dpi", "50"], (360, 210)),
        (["--width", "1000", "--height", "600"], (1000, 600)),
        (["--width", "1000", "--height", "600", "--dpi", "200"], (2000, 1200)),
        (["--width", "1440"], (1440, 840)),  # alone: the figure's proportions
        (["--height", "210"], (360, 210)),
    ],
)
def test_png_has_the_size_and_resolution_asked_for(size, expected, tmp_path, capsys):
    code, _, err = run(capsys, "export", *STABILITY, "--out", str(tmp_path / "f.png"), *size)
    assert code == 0, err
    assert png_size(tmp_path / "f.png") == expected


def test_svg_and_html_take_the_size(tmp_path, capsys):
    size = ["--width", "1000", "--height", "500"]  # Bokeh's default height, 600, is not written
    code, _, err = run(capsys, "export", *STABILITY, "--out", str(tmp_path / "f.svg"), *size)
    assert code == 0, err
    root = ET.parse(tmp_path / "f.svg").getroot()
    assert (root.get("width"), root.get("height")) == ("720pt", "360pt")  # 10 x 5 in
    code, _, err = run(capsys, "export", *STABILITY, "--out", str(tmp_path / "f.html"), *size)
    assert code == 0, err
    page = (tmp_path / "f.html").read_text(encoding="utf-8")
    assert '"width":1000' in page and '"height":500' in page


@pytest.mark.parametrize(
    "size",
    [
        ["--dpi", "49"],
        ["--dpi", "1201"],
        ["--dpi", "150.5"],
        ["--width", "199"],
        ["--height", "4001"],
        ["--width", "wide"],
        ["--height", "0"],
    ],
)
@pytest.mark.parametrize("command", ["export", "figures"])
def test_bad_size_exits_2_with_one_line(command, size, tmp_path, capsys):
    where = [*STABILITY, "--out", "f.png"] if command == "export" else ["--quick", "--out", "p"]
    code, out, err = run(
        capsys, command, *[str(tmp_path / a) if a in ("f.png", "p") else a for a in where], *size
    )
    assert code == 2, err
    assert out == "" and err.startswith("autobalancer: error:") and err.count("\n") == 1
    assert size[0].lstrip("-") in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())  # refused before anything is written


@pytest.mark.parametrize("suffix", ["svg", "html"])
def test_dpi_is_refused_for_svg_and_html(suffix, tmp_path, capsys):
    out_path = tmp_path / f"f.{suffix}"
    code, _, err = run(capsys, "export", *STABILITY, "--out", str(out_path), "--dpi", "300")
    assert code == 2 and err.count("\n") == 1
    assert f"dpi applies to PNG only; {suffix.upper()} scales to any resolution" in err
    assert not out_path.exists()


def test_figures_size_reaches_every_png(tmp_path, capsys, monkeypatch):
    """``figures --width --height --dpi`` sizes each figure (here paper 000, Fig. 5a only)."""
    from autobalancer import export as module

    real = module.paper_figures
    monkeypatch.setattr(
        module, "paper_figures", lambda quick: [f for f in real(quick) if f.stem.endswith("05a")]
    )
    size = ["--width", "800", "--height", "500", "--dpi", "150"]
    code, _, err = run(capsys, "figures", "--out", str(tmp_path), "--quick", *size)
    assert code == 0, err
    assert png_size(tmp_path / "paper000-fig05a.png") == (1200, 750)
    root = ET.parse(tmp_path / "paper000-fig05a.svg").getroot()
    assert (root.get("width"), root.get("height")) == ("576pt", "360pt")  # 8 x 5 in


@pytest.mark.parametrize(
    ("name", "sets"),
    [
        ("shaft-stability-map", ["omega_range=20:300:5", "damping_range=0:10:4"]),
        ("equilibrium-set", ["grid=16"]),  # a square map
    ],
)
def test_colour_bar_is_beside_the_map_at_any_size(name, sets, tmp_path, capsys, monkeypatch):
    """The colour bar neither covers the map nor drifts away from it, and everything is
    inside the figure, at the figure's own size and at wide and tall ones (issue 14)."""
    from matplotlib.figure import Figure

    drawn = []  # (map box, colour bar box: display pixels; figure box, ink box: inches)
    save = Figure.savefig

    def savefig(fig, *args, **kwargs):
        renderer = fig.canvas.get_renderer()
        data, bar = (ax.get_window_extent(renderer) for ax in fig.axes)
        drawn.append((data, bar, fig.bbox_inches, fig.get_tightbbox(renderer)))
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    for size in ([], ["--width", "1000", "--height", "500"], ["--width", "500", "--height", "900"]):
        argv = ["--figure", name, "--out", str(tmp_path / "f.png"), *size]
        code, _, err = run(capsys, "export", *argv, *[f"--set={s}" for s in sets])
        assert code == 0, err
    assert len(drawn) == 3
    for data, bar, figure, ink in drawn:
        assert data.x1 <= bar.x0 <= data.x1 + 20  # beside the map, a few pixels off
        assert data.y0 - 1 <= bar.y0 and bar.y1 <= data.y1 + 1
        assert figure.x0 <= ink.x0 and ink.x1 <= figure.x1 + 0.01  # nothing cut off
        assert figure.y0 <= ink.y0 and ink.y1 <= figure.y1 + 0.01


# -- HTML opened from file:// in a browser ---------------------------------------------------

#: Representatives of the HTML figures: a friction map, a shaft figure and a layout.
OFFLINE = {name: CASES[name][0] for name in ("equilibrium-set", "shaft-stability", "stick-slip")}


def open_offline(browser, path: Path) -> tuple[list[str], list[str]]:
    """Open ``path`` from file:// in a new page until Bokeh has drawn its plots; the URLs it
    requested that are neither files nor data, and its console errors."""
    page = browser.new_page()
    requests: list[str] = []
    errors: list[str] = []

    def request(r) -> None:
        if not r.url.startswith(("file://", "data:")):
            requests.append(r.url)

    page.on("request", request)
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.as_uri(), wait_until="networkidle")
    page.wait_for_function("() => Object.keys(window.Bokeh?.index ?? {}).length > 0")
    page.close()
    return requests, errors


def test_html_opens_offline_from_file(tmp_path, capsys):
    """Each HTML export, opened from file:// in chromium, requests nothing but files and
    logs no console error once Bokeh has drawn it."""
    playwright = pytest.importorskip("playwright.sync_api")
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Debian's chromium is not installed")
    for name, sets in OFFLINE.items():
        export_json(capsys, name, "html", tmp_path / f"{name}.html", sets)
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        try:
            for name in OFFLINE:
                requests, errors = open_offline(browser, tmp_path / f"{name}.html")
                assert (name, requests, errors) == (name, [], [])
        finally:
            browser.close()
