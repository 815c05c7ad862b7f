"""Property-based fuzz of the command line and of the Python API (issue 17).

Every case (a command line, or an API call with its parameters) runs in a child forked
from this process, with a wall-clock limit (:data:`TIMEOUT`) and an address-space limit
(:data:`MEMORY`, ``RLIMIT_AS``), so a hang or a memory blow-up is a failing case, not a
killed CI job. A case passes when it ends

* with status 0 and, with ``--json``, exactly one JSON object of finite numbers (NaN and
  Infinity are refused by the parser) with ``null`` only in the fields a result documents
  as possibly missing (:attr:`autobalancer.results.Result.MISSING`), or
* with a non-zero status and exactly one line on stderr starting ``autobalancer: error:``
  that is not an internal error (a missing check), and no traceback.

The generators draw every command (but ``serve``) with its options, and ``--set`` over
every parameter of both models; the API's functions with parameter overrides and their
arguments. Half the command lines are tame (valid, small options: few runs, coarse grids,
short times; parameters near their defaults), so that they compute something; the others
are wild: extreme values (0, negative, subnormal, 1e308, nan, inf, huge integers, text, empty,
lists, keys of the other model, options of other commands), which must be refused quickly.

Seeded (derandomized) and bounded for CI (``AUTOBALANCER_FUZZ_CLI``, ``_API``: the
numbers of cases). A bigger, randomized run that records every case instead of stopping
at the first failure (one JSON line each, ``failure`` null where it passed)::

    AUTOBALANCER_FUZZ_EXAMPLES=1000 AUTOBALANCER_FUZZ_SEED=1 \\
    AUTOBALANCER_FUZZ_LOG=fuzz.jsonl python -m pytest -n0 tests/test_fuzz.py
"""

from __future__ import annotations

import atexit
import json
import math
import os
import resource
import shutil
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from autobalancer.cli import build_parser, main
from autobalancer.errors import AutobalancerError
from autobalancer.friction.params import FrictionParams
from autobalancer.shaft.params import ShaftParams

#: Wall-clock limit of one case, s.
TIMEOUT = float(os.environ.get("AUTOBALANCER_FUZZ_TIMEOUT", "60"))
#: Address-space limit of one case, bytes.
MEMORY = 4 * 2**30

#: Working folder of the children (removed at exit).
SCRATCH = tempfile.mkdtemp(prefix="autobalancer-fuzz-cwd-")
atexit.register(shutil.rmtree, SCRATCH, True)

#: Exploration mode (module docstring): examples per test, seed, log file.
EXAMPLES = int(os.environ.get("AUTOBALANCER_FUZZ_EXAMPLES", "0"))
SEED = os.environ.get("AUTOBALANCER_FUZZ_SEED")
LOG = os.environ.get("AUTOBALANCER_FUZZ_LOG")


# --------------------------------------------------------------------------- isolation


@dataclass
class Outcome:
    """How a case ended: ``status`` (None: killed at the time limit), its output, its
    wall-clock time (s) and peak resident memory (bytes)."""

    status: int | None
    stdout: str
    stderr: str
    seconds: float
    peak: int


def isolated(target: Callable[[], int], timeout: float = TIMEOUT) -> Outcome:
    """Run ``target()`` (returning an exit status) in a forked child whose address space is
    limited to :data:`MEMORY` and whose stdout and stderr are captured; kill its process
    group at ``timeout`` s."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.monotonic()
        pid = os.fork()
        if pid == 0:  # the child: never returns into pytest
            status = 1
            try:
                os.setpgid(0, 0)
                os.chdir(SCRATCH)  # relative paths (an empty --out) never reach the tree
                resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                sys.stdout = open(1, "w", encoding="utf-8", closefd=False)
                sys.stderr = open(2, "w", encoding="utf-8", closefd=False)
                status = target()
            except SystemExit as exit:
                code = exit.code
                status = code if isinstance(code, int) else (0 if code is None else 1)
            except BaseException:
                traceback.print_exc()
                status = 1
            finally:
                try:
                    sys.stdout.flush()
                    sys.stderr.flush()
                finally:
                    os._exit(status & 0xFF)
        status = None
        deadline = start + timeout
        while True:
            done, code, usage = os.wait4(pid, os.WNOHANG)
            if done:
                status = os.waitstatus_to_exitcode(code)
                break
            if time.monotonic() > deadline:
                try:
                    os.killpg(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                _, code, usage = os.wait4(pid, 0)
                break
            time.sleep(0.005)
        seconds = time.monotonic() - start
        out.seek(0)
        err.seek(0)
        return Outcome(
            status,
            out.read().decode("utf-8", "replace"),
            err.read().decode("utf-8", "replace"),
            seconds,
            usage.ru_maxrss * 1024,
        )


def _missing_fields() -> frozenset[str]:
    """Every key a result documents as possibly missing: its :attr:`Result.MISSING`, and
    the keys its :attr:`Result.FIELDS` describe as ``null`` in some case."""
    import importlib

    from autobalancer.results import Result

    for module in RESULT_MODULES:
        try:
            importlib.import_module(f"autobalancer.{module}")
        except ImportError:  # a module that is not (or no longer) there
            pass
    keys: set[str] = set()
    todo = list(Result.__subclasses__())
    while todo:
        cls = todo.pop()
        todo += cls.__subclasses__()
        keys |= {name.split(".")[-1] for name in cls.MISSING}  # patterns: speed*
        keys |= {key for key, text in cls.FIELDS.items() if "null" in text}
    return frozenset(keys)


RESULT_MODULES = [
    *(f"friction.{m}" for m in ("simulation", "startup", "equilibrium_set", "viscous")),
    "friction.identification",
    *(f"shaft.{m}" for m in ("campbell_diagram", "response", "equilibria", "forced_response")),
    *(f"shaft.{m}" for m in ("shapes", "branch", "modal", "placement")),
    "shaft.stick_slip",
    "friction.basins",
]


def _reject_constant(name: str):
    raise ValueError(f"non-finite number {name} in JSON")


def _nulls(value: Any, key: str = "", found: list | None = None) -> list[str]:
    """The keys under which ``value`` holds null (a list's items count under its key)."""
    found = [] if found is None else found
    if isinstance(value, dict):
        for k, v in value.items():
            _nulls(v, str(k), found)
    elif isinstance(value, list):
        for v in value:
            _nulls(v, key, found)
    elif value is None:
        found.append(key)
    return found


def verdict(outcome: Outcome, json_out: bool, allowed_null: frozenset[str]) -> str | None:
    """Why ``outcome`` fails the contract (module docstring), or None when it passes."""
    if outcome.status is None:
        return f"hang: killed after {outcome.seconds:.0f} s"
    if "Traceback" in outcome.stderr:
        return "traceback: " + outcome.stderr.strip().splitlines()[-1][:300]
    if outcome.status == 0:
        if not json_out:
            return None
        try:
            data = json.loads(outcome.stdout, parse_constant=_reject_constant)
        except ValueError as exc:
            return f"bad JSON: {exc}: {outcome.stdout[:200]!r}"
        if outcome.stdout.count("\n") != 1 or not isinstance(data, dict):
            return f"not one JSON object: {outcome.stdout[:200]!r}"
        nulls = sorted({k for k in _nulls(data) if not _may_be_null(k, allowed_null)})
        return f"null in numeric fields {nulls}" if nulls else None
    lines = outcome.stderr.strip().splitlines()
    if len(lines) != 1 or not lines[0].startswith("autobalancer: error: "):
        return f"status {outcome.status}, not one error line: {outcome.stderr[-600:]!r}"
    if "internal error" in lines[0] or "MemoryError" in lines[0]:
        return lines[0][:400]
    return None


def _may_be_null(key: str, allowed: frozenset[str]) -> bool:
    """``key`` (or it without its item number) matches a pattern of ``allowed``."""
    return any(fnmatchcase(k, pattern) for k in (key, _base(key)) for pattern in allowed)


def _base(key: str) -> str:
    """A key without its item number (``speed2`` -> ``speed``)."""
    return key.rstrip("0123456789") or key


def record(kind: str, case: Any, outcome: Outcome, failure: str | None) -> None:
    """Raise on ``failure``, or in exploration mode log every case to :data:`LOG`."""
    if LOG:
        line = {
            "kind": kind,
            "case": case,
            "status": outcome.status,
            "seconds": round(outcome.seconds, 2),
            "peak_mb": round(outcome.peak / 2**20),
            "failure": failure,
            "error": outcome.stderr.strip()[-300:] if outcome.status else None,
        }
        with open(LOG, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(line, default=repr) + "\n")
        return
    assert failure is None, f"{case!r}: {failure}"


# --------------------------------------------------------------------------- generators

FRICTION_KEYS = list(FrictionParams.specs())
SHAFT_KEYS = list(ShaftParams.specs())

EXTREME_TEXT = [
    "0",
    "-0",
    "-1",
    "1e-320",
    "5e-324",
    "-1e-320",
    "1e-51",
    "1e-50",
    "1e50",
    "1e51",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "9" * 40,
    "-" + "9" * 40,
    "1" + "0" * 400,
    "abc",
    "",
    " ",
    "0x10",
    "1_000",
    "True",
    "[1]",
    "1,",
    ",",
    "1e",
    "\u00b9",
]

SCALES = [0.0, 1e-6, 1e-3, 0.1, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e6, 1e12, -1.0]


def _float_text(x: float) -> str:
    return repr(float(x))


@st.composite
def value_text(draw, default: Any = None) -> str:
    """One ``--set`` value: extreme, a scaled default, any float, a small integer, or a
    list of such."""

    def one() -> str:
        kind = draw(st.integers(0, 5))
        if kind == 0:
            return draw(st.sampled_from(EXTREME_TEXT))
        if kind in (1, 2) and isinstance(default, int | float):
            return _float_text(default * draw(st.sampled_from(SCALES)))
        if kind == 3:
            return _float_text(draw(st.floats(allow_nan=True, allow_infinity=True)))
        if kind == 4:
            return str(draw(st.integers(-3, 70)))
        return draw(st.text(max_size=6))

    count = draw(st.sampled_from([1, 1, 1, 1, 2, 3, 17]))
    return ",".join(one() for _ in range(count))


def _defaults(cls) -> dict[str, Any]:
    from autobalancer.presets import DEFAULTS, load

    params = load(DEFAULTS[cls.model]).params
    out = {}
    for name, value in params.to_dict().items():
        if isinstance(value, list):
            value = value[0] if value else 1.0
        out[name] = value
    return out


FRICTION_DEFAULTS = _defaults(FrictionParams)
SHAFT_DEFAULTS = _defaults(ShaftParams)


@st.composite
def assignment(draw, model: str, wild: bool = True) -> str:
    """One ``KEY=VALUE`` of ``model``: near its default, or if ``wild`` anything (now and
    then of the other model, or malformed)."""
    own, other = (
        (FRICTION_DEFAULTS, SHAFT_DEFAULTS)
        if model == "friction"
        else (SHAFT_DEFAULTS, FRICTION_DEFAULTS)
    )
    pick = draw(st.integers(0, 19)) if wild else 3
    if pick == 0:
        return draw(st.sampled_from(["", "=", "omega", "=1", "nope=1", " omega = 1 ", "a=b=c"]))
    defaults = other if pick == 1 else own
    key = draw(st.sampled_from(sorted(defaults)))
    default = defaults[key]
    if pick % 2:  # plausible: near the default, so that more cases compute something
        if isinstance(default, int):
            return f"{key}={draw(st.integers(max(0, default - 2), default + 3))}"
        return f"{key}={_float_text(default * draw(st.sampled_from(PLAUSIBLE)))}"
    return f"{key}={draw(value_text(default))}"


PLAUSIBLE = [0.5, 0.9, 1.1, 2.0, 10.0, 0.1, 1e-3, 1e3]


def _range_text(draw, lo: float, hi: float, count: int, wild: bool = True) -> str:
    if wild and draw(st.integers(0, 3)) == 0:  # extreme
        return draw(
            st.sampled_from(
                [
                    "1:2",
                    "0:10:3",
                    "-5:10:3",
                    "1e308:1e308:2",
                    "nan:1:2",
                    "1:inf:2",
                    "1:2:0",
                    "1:2:100000",
                    "1:2:1.5",
                    "5e-324:1e-320:2",
                    "1e50:1e50:1",
                    "1e-50:1e-49:2",
                    "a:b:c",
                    "",
                ]
            )
        )
    a = draw(st.floats(lo, hi))
    b = draw(st.floats(lo, hi))
    return f"{a!r}:{b!r}:{draw(st.integers(1, count))}"


def _small(draw, wild: bool, valid: list[str], extreme: list[str]) -> str:
    """One of ``valid``, or in a wild case now and then one of ``extreme``."""
    if wild and draw(st.integers(0, 3)) == 0:
        return draw(st.sampled_from(extreme))
    return draw(st.sampled_from(valid))


BAD_NUMBERS = ["0", "-1", "nan", "inf", "1e308", "5e-324", "1e-320", "abc", "", "9" * 30]
BAD_INTS = ["0", "-1", "1.5", "abc", "", "9" * 30, "1000000000", "1e3"]


@st.composite
def command_line(draw, tmp: Path) -> list[str]:
    """A command line of any command but ``serve`` (``tmp``: a folder for its files)."""
    command = draw(st.sampled_from(COMMANDS))
    # A tame case has valid options and plausible parameters (so it computes something);
    # a wild one anything.
    wild = draw(st.booleans())
    argv = [command]
    shaft = command in SHAFT_COMMANDS
    model = "flexible-shaft" if shaft else "friction"
    opts: list[list[str]] = []
    out_valid = [str(tmp / "out.csv"), str(tmp / "sub" / "out.csv")]
    out_bad = [str(tmp / "rotor.toml" / "x.csv"), str(tmp), ""]
    if command not in ("export", "figures", "import-ross"):
        if wild and draw(st.integers(0, 5)) == 0:
            preset = draw(
                st.sampled_from(
                    ["cd-drive", "flexible-shaft", "ross-example", "nope", str(tmp / "x.toml"), ""]
                )
            )
            opts.append(["--preset", preset])
        for _ in range(draw(st.integers(0, 4))):
            opts.append(["--set", draw(assignment(model, wild))])
        if draw(st.integers(0, 5)) == 0:
            opts.append(["--out", _small(draw, wild, out_valid, out_bad)])
    if command == "equilibria" and draw(st.booleans()):
        opts.append(["--no-balls"])
    if command in ("stability", "campbell", "unbalance-response", "stability-map"):
        if not wild or draw(st.integers(0, 20)):
            opts.append(["--omega", _range_text(draw, 1.0, 2000.0, 4, wild)])
    if command == "stability-map":
        if not wild or draw(st.integers(0, 20)):
            opts.append(["--damping", _range_text(draw, 0.0, 10.0, 3, wild)])
        if draw(st.integers(0, 3)) == 0:
            opts.append(["--workers", _small(draw, wild, ["1", "2"], BAD_INTS)])
    if command == "design-placement":
        if not wild or draw(st.integers(0, 10)):
            opts.append(
                ["--grid", _small(draw, wild, ["0.3:1.7:3", "0.5:1.5:2"], ["1:2", "-1:5:3"])]
            )
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--cases", _small(draw, wild, ["1", "2"], BAD_INTS)])
        if draw(st.integers(0, 3)) == 0:
            opts.append(["--unbalance-z", _small(draw, wild, ["1", "0.8:1.2"], ["-1", "x", "1:"])])
        if draw(st.integers(0, 3)) == 0:
            opts.append(["--objective", _small(draw, wild, ["worst", "expected"], ["x"])])
    if command == "shaft-friction-set":
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--mu", _small(draw, wild, ["0", "0.003", "0.05"], BAD_NUMBERS)])
        if draw(st.integers(0, 2)) == 0:
            opts.append(["--grid", _small(draw, wild, ["2", "16", "64"], [*BAD_INTS, "1", "1025"])])
        if draw(st.integers(0, 2)) == 0:
            opts.append(["--balancer", _small(draw, wild, ["1", "2"], [*BAD_INTS, "3"])])
    if command == "shaft-stick-slip":
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--mu", _small(draw, wild, ["0", "0.02", "0.1"], BAD_NUMBERS)])
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--runs", _small(draw, wild, ["1", "2"], [*BAD_INTS, "1000000000000"])])
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--t-max", _small(draw, wild, ["0.5", "1"], BAD_NUMBERS)])
        if draw(st.booleans()):
            opts.append(["--seed", _small(draw, wild, ["0", "1"], ["-1", str(2**32)])])
        if draw(st.integers(0, 3)) == 0:
            opts.append(["--no-drag"])
        if draw(st.integers(0, 3)) == 0:
            opts.append(["--workers", _small(draw, wild, ["1", "2"], BAD_INTS)])
    if command == "friction-basins":
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--grid", _small(draw, wild, ["2", "3", "4"], [*BAD_INTS, "1", "1025"])])
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--t-max", _small(draw, wild, ["0.05", "0.2"], BAD_NUMBERS)])
        if draw(st.integers(0, 2)) == 0:
            opts.append(["--dt", _small(draw, wild, ["5e-4", "1e-3"], BAD_NUMBERS)])
        if draw(st.integers(0, 2)) == 0:
            opts.append(["--table", _small(draw, wild, ["origin", "whirl"], ["x"])])
        if draw(st.integers(0, 3)) == 0:
            opts.append(["--workers", _small(draw, wild, ["1", "2"], BAD_INTS)])
    if command in ("campbell", "mode-shapes") and draw(st.booleans()):
        opts.append(["--balls", _small(draw, wild, ["locked", "free"], ["held", ""])])
    if command == "campbell" and draw(st.booleans()):
        opts.append(["--damping", _small(draw, wild, ["logdec", "ratio"], ["q"])])
    if command in ("campbell", "mode-shapes") and draw(st.booleans()):
        opts.append(["--modes", _small(draw, wild, ["1", "2", "4", "12"], BAD_INTS)])
    if command in ("mode-shapes", "deflected-shape") and draw(st.booleans()):
        opts.append(["--points", _small(draw, wild, ["2", "3", "50"], [*BAD_INTS, "1", "5002"])])
    if command == "simulate":
        if not wild or draw(st.integers(0, 20)):
            opts.append(["--t-end", _small(draw, wild, ["0.001", "0.01", "0.03"], BAD_NUMBERS)])
        if draw(st.booleans()):
            opts.append(["--no-balls"])
        if draw(st.integers(0, 2)) == 0:
            opts.append(["--h", _small(draw, wild, ["1e-4", "2e-5", "1e-3", "1"], BAD_NUMBERS)])
        if draw(st.integers(0, 2)) == 0:
            opts.append(
                ["--rho-inf", _small(draw, wild, ["0", "0.5", "1"], ["-1", "2", "nan", "inf"])]
            )
        if draw(st.integers(0, 2)) == 0:
            opts.append(["--sample", _small(draw, wild, ["1e-3", "1e-4", "0.005"], BAD_NUMBERS)])
        if draw(st.integers(0, 2)) == 0:
            opts.append(
                [
                    "--ramp",
                    _small(draw, wild, ["0:0.01", "100:1", "1e3:0.1"], ["1", "-1:1", "0:0", "a:b"]),
                ]
            )
    if command in ("friction-set", "friction-sweep") and draw(st.integers(0, 10)):
        opts.append(["--grid", _small(draw, wild, ["1", "2", "8", "32"], [*BAD_INTS, "100000"])])
    if command == "friction-sweep":
        choices = ["omega", "mu", "both", "none"] if wild else ["omega", "mu"]
        which = draw(st.sampled_from(choices))
        if which in ("omega", "both"):
            opts.append(["--omega", _range_text(draw, 1.0, 2000.0, 3, wild)])
        if which in ("mu", "both"):
            opts.append(["--mu", _range_text(draw, 0.0, 0.02, 3, wild)])
    if command in ("friction-sim", "friction-startup"):
        if not wild or draw(st.integers(0, 10)):
            opts.append(
                ["--runs", _small(draw, wild, ["1", "2", "3"], [*BAD_INTS, "1000000000000"])]
            )
        if draw(st.booleans()):
            opts.append(
                ["--seed", _small(draw, wild, ["0", "1", str(2**32 - 1)], ["-1", str(2**32)])]
            )
        if draw(st.integers(0, 2)) == 0:
            opts.append(["--workers", _small(draw, wild, ["1", "2"], BAD_INTS)])
    if command == "friction-sim":
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--t-max", _small(draw, wild, ["0.05", "0.2", "0.5"], BAD_NUMBERS)])
        if draw(st.integers(0, 2)) == 0:
            opts.append(["--dt", _small(draw, wild, ["5e-4", "1e-3", "0.01"], BAD_NUMBERS)])
    if command == "friction-startup" and draw(st.booleans()):
        opts.append(["--omega-final", _small(draw, wild, ["50", "216", "400"], BAD_NUMBERS)])
    if command == "friction-identify":
        if not wild or draw(st.integers(0, 10)):
            opts.append(
                ["--omega-dot-slip", _small(draw, wild, ["28.89", "0", "-3", "1e5"], BAD_NUMBERS)]
            )
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--omega-slip", _small(draw, wild, ["30.2", "1", "1e4"], BAD_NUMBERS)])
    if command == "import-ross":
        missing = [str(tmp / "missing.toml"), str(tmp), ""]
        argv.append(_small(draw, wild, [str(tmp / "rotor.toml")], missing))
        if not wild or draw(st.integers(0, 10)):
            opts.append(["--out", _small(draw, wild, [str(tmp / "r.toml")], out_bad)])
        if draw(st.booleans()):
            opts.append(["--speed", _small(draw, wild, ["100", "1000"], BAD_NUMBERS)])
        if draw(st.booleans()):
            opts.append(["--average-anisotropic"])
        for _ in range(draw(st.integers(0, 2))):
            opts.append(["--set", draw(assignment("flexible-shaft", wild))])
    if command == "export":
        figure = draw(st.sampled_from([*FIGURE_NAMES, "nope"] if wild else FIGURE_NAMES))
        if wild and draw(st.integers(0, 6)) == 0:
            opts.append(["--list"])
        else:
            opts.append(["--figure", figure])
            suffixes = [".png", ".svg", ".html", ".txt", ""] if wild else [".png", ".svg", ".html"]
            suffix = draw(st.sampled_from(suffixes))
            opts.append(["--out", _small(draw, wild, [str(tmp / f"fig{suffix}")], out_bad)])
            if wild and draw(st.integers(0, 3)) == 0:
                opts.append(["--format", draw(st.sampled_from(["png", "SVG", "html", "gif"]))])
            model = FIGURE_MODELS.get(figure, "friction")
            opts += [["--set", s] for s in draw(export_options(figure, wild))]
            for _ in range(draw(st.integers(0, 2))):
                opts.append(["--set", draw(assignment(model, wild))])
            if wild and draw(st.integers(0, 6)) == 0:
                opts.append(["--preset", draw(st.sampled_from(["cd-drive", "flexible-shaft"]))])
    if command == "figures":
        # Writing every figure takes most of a minute: bad folders only (a valid one is
        # tested by tests/test_export.py).
        bad = ["", str(tmp / "rotor.toml"), str(tmp / "rotor.toml" / "papers")]
        opts.append(["--out", draw(st.sampled_from(bad))])
        opts.append(["--quick"])
    if command not in ("figures", "export", "presets") or draw(st.booleans()):
        if draw(st.integers(0, 5)):
            opts.append(["--json"])
    if wild and draw(st.integers(0, 15)) == 0:  # an option of another command
        opts.append(draw(st.sampled_from([["--runs", "2"], ["--grid", "8"], ["--seed", "1"]])))
    for opt in draw(st.permutations(opts)):
        argv += opt
    return argv


#: Small values of the figures' options, so that a valid export takes a second or two.
EXPORT_OPTIONS = {
    "grid": ["8", "16", "0", "1e9"],
    "runs": ["2", "0", "1000000000"],
    "seed": ["1", "-1"],
    "t_max": ["0.2", "0", "1e308"],
    "t_end": ["0.01", "0", "1e308"],
    "omega_range": ["100:300:3", "1:2", "1e308:1e308:2"],
    "mu_range": ["0:0.01:3", "-1:1:2"],
    "damping_range": ["0.5:5:2", "nan:1:2"],
}


@st.composite
def export_options(draw, figure: str, wild: bool = True) -> list[str]:
    """Small figure options (always, so valid exports are cheap), now and then extreme."""
    from autobalancer.export import FIGURES

    spec = FIGURES.get(figure)
    if spec is None:
        return []
    out = []
    for key in spec.options:
        values = EXPORT_OPTIONS.get(key)
        if values is None:
            continue
        extreme = wild and draw(st.integers(0, 7)) == 0
        value = draw(st.sampled_from(values)) if extreme else values[0]
        out.append(f"{key}={value}")
    return out


def _commands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return [name for name in sub.choices if name != "serve"]


COMMANDS = _commands()
SHAFT_COMMANDS = {
    "design-placement",
    "shaft-friction-set",
    "shaft-stick-slip",
    "stability-map",
    "frequencies",
    "equilibria",
    "stability",
    "campbell",
    "unbalance-response",
    "mode-shapes",
    "deflected-shape",
    "simulate",
    "import-ross",
}


def _figures() -> tuple[list[str], dict[str, str]]:
    from autobalancer.export import FIGURES

    return list(FIGURES), {name: spec.model for name, spec in FIGURES.items()}


FIGURE_NAMES, FIGURE_MODELS = _figures()


def _run_cli(argv: list[str]) -> Callable[[], int]:
    def target() -> int:
        return main(argv)

    return target


def _fuzz_settings(examples: int):
    """CI: derandomized, ``examples`` cases; exploration: :data:`EXAMPLES`, :data:`SEED`,
    no shrinking."""
    common = {
        "deadline": None,
        "database": None,
        "suppress_health_check": list(HealthCheck),
        "print_blob": False,
    }
    if EXAMPLES:
        return settings(max_examples=EXAMPLES, phases=[Phase.generate], **common)
    return settings(max_examples=examples, derandomize=True, **common)


def _seeded(test):
    if EXAMPLES and SEED is not None:
        from hypothesis import seed

        return seed(int(SEED))(test)
    return test


@pytest.fixture(scope="module")
def workdir():
    with tempfile.TemporaryDirectory(prefix="autobalancer-fuzz-") as tmp:
        path = Path(tmp)
        _write_rotor(path / "rotor.toml")
        (path / "x.toml").write_text('model = "friction"\n[parameters]\nmu = -1\n')
        yield path


def _write_rotor(path: Path) -> None:
    """A small ROSS rotor file where ROSS is installed (else a file that is not one)."""
    try:
        import ross as rs
    except Exception:
        path.write_text("not a rotor\n")
        return
    try:
        steel = rs.Material(name="Steel", rho=7810, E=211e9, G_s=81.2e9)
        shaft = [rs.ShaftElement(0.25, idl=0.0, odl=0.05, material=steel) for _ in range(4)]
        disk = rs.DiskElement.from_geometry(n=2, material=steel, width=0.07, i_d=0.05, o_d=0.28)
        bearings = [rs.BearingElement(n=n, kxx=1e6, cxx=0) for n in (0, 4)]
        rs.Rotor(shaft, [disk], bearings).save(path)
    except Exception:
        path.write_text("not a rotor\n")


def _warm_up() -> None:
    """Import what the commands import, before the children fork (each then starts warm)."""
    import autobalancer.export
    import autobalancer.friction.simulation
    import autobalancer.shaft.response  # noqa: F401


@_seeded
@_fuzz_settings(examples=int(os.environ.get("AUTOBALANCER_FUZZ_CLI", "120")))
@given(data=st.data())
def test_command_line_fuzz(workdir, data):
    """Every command line ends in a result or one clear line (module docstring)."""
    _warm_up()
    argv = data.draw(command_line(workdir), label="argv")
    outcome = isolated(_run_cli(argv))
    record("cli", argv, outcome, verdict(outcome, "--json" in argv, ALLOWED_NULL))


#: Keys that may be null: documented as missing, and the inner keys of the start-up
#: comparison's summaries (its FIELDS describe them under "direct" and "staged").
ALLOWED_NULL = _missing_fields() | {
    "median_amplitude",
    "max_amplitude",
    "fraction_settled_worse_than_without",
    "warning",
}


# --------------------------------------------------------------------------- the API


def _py_value(draw, default: Any) -> Any:
    if draw(st.booleans()):  # plausible: near the default, so that more cases compute
        if isinstance(default, int):
            return draw(st.integers(max(0, default - 2), default + 3))
        return default * draw(st.sampled_from(PLAUSIBLE))
    kind = draw(st.integers(0, 6))
    if kind == 0:
        return draw(
            st.sampled_from(
                [0, -1, 5e-324, 1e-320, 1e308, -1e308, math.nan, math.inf, -math.inf, 10**40]
            )
        )
    if kind in (1, 2, 3) and isinstance(default, int | float):
        return default * draw(st.sampled_from(SCALES))
    if kind == 4:
        return draw(st.floats(allow_nan=True, allow_infinity=True))
    if kind == 5:
        return draw(st.sampled_from(["1", "x", "", None, True, [], [1.0, 2.0], (0.1,) * 17]))
    return draw(st.integers(-2, 40))


@st.composite
def api_call(draw) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """A function of the API, parameter overrides of its model, and its arguments."""
    name = draw(st.sampled_from(sorted(API_ARGUMENTS)))
    model = "flexible-shaft" if name.startswith("shaft.") else "friction"
    defaults = SHAFT_DEFAULTS if model == "flexible-shaft" else FRICTION_DEFAULTS
    overrides = {}
    for _ in range(draw(st.integers(0, 3))):
        key = draw(st.sampled_from(sorted(defaults)))
        overrides[key] = _py_value(draw, defaults[key])
    arguments = {}
    for key, (valid, extreme) in API_ARGUMENTS[name].items():
        pool = extreme if draw(st.integers(0, 4)) == 0 else valid
        arguments[key] = draw(st.sampled_from(pool))
    return name, overrides, arguments


SPEEDS = [[100.0, 300.0], [250.0], [50.0, 150.0, 400.0]]
BAD_SPEEDS = [[], [0.0], [-1.0], [math.nan], [math.inf], [1e308], [5e-324], [[1.0]], "x"]
BAD_COUNT = [0, -1, 10**9, 2.5, "x", None, True]
BAD_TIME = [0.0, -1.0, math.nan, math.inf, 1e308, 5e-324, "x", None]

#: Function -> argument -> (valid small values, extreme values).
API_ARGUMENTS: dict[str, dict[str, tuple[list, list]]] = {
    "shaft.frequencies": {},
    "shaft.find_equilibria": {"balls": ([True, False], [None, 0, "x"])},
    "shaft.stability": {"omegas": (SPEEDS, BAD_SPEEDS)},
    "shaft.stability_map": {
        "omegas": (SPEEDS, BAD_SPEEDS),
        "dampings": ([[1.0, 3.6], [0.5]], [[], [-1.0], [math.nan], [1e308]]),
    },
    "shaft.campbell": {
        "omegas": (SPEEDS, BAD_SPEEDS),
        "balls": (["locked", "free"], ["x", None]),
        "modes": ([2, 4], BAD_COUNT),
    },
    "shaft.unbalance_response": {"omegas": (SPEEDS, BAD_SPEEDS)},
    "shaft.mode_shapes": {
        "balls": (["locked", "free"], ["x"]),
        "modes": ([1, 4], BAD_COUNT),
        "points": ([2, 21], BAD_COUNT),
    },
    "shaft.deflected_shape": {"points": ([2, 21], BAD_COUNT)},
    "shaft.simulate": {
        "t_end": ([0.002, 0.01], BAD_TIME),
        "h": ([5e-5, 2e-4], BAD_TIME),
        "rho_inf": ([0.0, 0.9, 1.0], [-1.0, 2.0, math.nan]),
        "balls": ([True, False], [None]),
        "sample": ([2e-4, 1e-3], BAD_TIME),
    },
    "shaft.simulate_stick_slip": {
        "mu": ([0.0, 0.05, [0.02, 0.1]], [-1.0, math.nan, 2e3, "x", [0.1]]),
        "t_max": ([0.5, 1.0], BAD_TIME),
        "drag": ([True, False], [None, "x"]),
    },
    "friction.equilibrium_set_map": {
        "grid": ([4, 16], BAD_COUNT),
        "omega": ([None, 100.0, 400.0], BAD_TIME),
        "covering": ([True, False], [None]),
    },
    "friction.set_fraction_sweep": {
        "grid": ([4, 16], BAD_COUNT),
        "omega": ([[100.0, 300.0], None], BAD_SPEEDS),
        "mu": ([None, [0.0, 0.005]], [[-1.0], [math.nan], [2.0]]),
    },
    "friction.analyse_viscous": {},
    "friction.random_runs": {
        "runs": ([1, 2], BAD_COUNT),
        "seed": ([0, 1], [-1, 2**40, "x"]),
        "t_max": ([0.05, 0.3], BAD_TIME),
    },
    "friction.compare_startup": {
        "runs": ([1, 2], BAD_COUNT),
        "seed": ([0], [-1]),
        "omega_final": ([None, 100.0], BAD_TIME),
        "spin_up": ([0.05], BAD_TIME),
        "dwell": ([0.05], BAD_TIME),
        "final_ramp": ([0.05], BAD_TIME),
        "settle_after": ([0.05], BAD_TIME),
    },
    "friction.identify_friction": {
        "omega_dot_slip": ([28.89, 0.0, -5.0], [math.nan, math.inf, 1e308, "x"]),
        "omega_slip": ([30.2, 1.0], BAD_TIME),
    },
}


def _run_api(name: str, overrides: dict, arguments: dict) -> Callable[[], int]:
    """Call ``name`` the way a user would; print its to_dict() as JSON, or an error as the
    command line does."""

    def target() -> int:
        import numpy as np

        import autobalancer as ab

        try:
            model = "flexible-shaft" if name.startswith("shaft.") else "cd-drive"
            params = ab.load(model).params.replace(**overrides)
            package, function = name.split(".")
            func = getattr(getattr(ab, package), function)
            args = dict(arguments)
            positional = []
            keys = ("omegas", "dampings", "t_end", "omega_dot_slip", "omega_slip")
            if name == "friction.equilibrium_set_map":
                keys = ("grid",)
            for key in keys:
                if key in args:
                    value = args.pop(key)
                    positional.append(np.asarray(value) if isinstance(value, list) else value)
            for key in ("omega", "mu"):
                if isinstance(args.get(key), list):
                    args[key] = np.asarray(args[key])
            if name == "friction.random_runs":
                positional = [args.pop("runs"), args.pop("seed")]
            if name == "shaft.simulate_stick_slip":
                positional = [args.pop("mu")]
            result = func(params, *positional, **args)
            print(json.dumps(result.to_dict(), allow_nan=False))
        except AutobalancerError as exc:
            print(f"autobalancer: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
        return 0

    return target


@_seeded
@_fuzz_settings(examples=int(os.environ.get("AUTOBALANCER_FUZZ_API", "120")))
@given(call=api_call())
def test_api_fuzz(call):
    """Every API call ends in a result of finite numbers or an AutobalancerError."""
    _warm_up()
    outcome = isolated(_run_api(*call))
    record("api", call, outcome, verdict(outcome, True, ALLOWED_NULL))


# --------------------------------------------------------------------------- the harness


def test_the_harness_catches_a_hang_a_blow_up_and_a_traceback():
    def hang() -> int:
        time.sleep(30)
        return 0

    def blow_up() -> int:
        import numpy as np

        np.ones(2 * MEMORY // 8)  # more than the limit: a MemoryError
        return 0

    def crash() -> int:
        raise RuntimeError("boom")

    outcome = isolated(hang, timeout=0.5)
    assert outcome.status is None and verdict(outcome, False, frozenset()).startswith("hang")
    assert "MemoryError" in verdict(isolated(blow_up), False, frozenset())
    assert verdict(isolated(crash), False, frozenset()).startswith("traceback")
    allowed = frozenset({"settle_time"})
    ok = Outcome(0, '{"a": 1, "runs": [{"settle_time": null}]}\n', "", 0.0, 0)
    assert verdict(ok, True, allowed) is None
    assert "non-finite" in verdict(Outcome(0, '{"a": NaN}\n', "", 0.0, 0), True, allowed)
    assert "null" in verdict(Outcome(0, '{"a": null}\n', "", 0.0, 0), True, allowed)
    two = Outcome(2, "", "autobalancer: error: a\nb\n", 0.0, 0)
    assert "not one error line" in verdict(two, False, allowed)
