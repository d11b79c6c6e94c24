"""Fuzz the command line with hostile input: every one gets exit 2, one line, no output file.

Each example is invalid by construction (the strategies below build inputs
that no valid file or argument list can be), so the expected answer is
always the same: exit status 2, nothing on stdout, exactly one line
``erectctl...error...`` on stderr, no traceback, and no file in the output
directory.  The numerics are replaced by a tripwire: an example that got
past the checks fails the test instead of starting a run.

Input files are listed in :data:`INPUT_FILES`, one :class:`InputKind` per
kind of file the command line reads (today the parameter files of
``--params`` / ``--nominal``).  A new kind (e.g. campaign specs for
``erectctl campaign``) is one more entry: a strategy of hostile contents and
the command lines that read such a file.

The number of examples is bounded (:data:`EXAMPLES`, 60 per property; set
``ERECTCTL_FUZZ_EXAMPLES=2000`` for a longer hunt) so that the suite stays
fast; hypothesis' database is not used (``database=None``) and the draws are
the same on every run (``derandomize``).
"""

import dataclasses
import json
import math
import os
import pathlib
import tempfile
from dataclasses import dataclass
from typing import Callable

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import erectctl
import erectctl.analysis.frest
import erectctl.reports
import erectctl.reports.runs
import erectctl.reports.studies
import erectctl.simulation
from erectctl import cli
from erectctl.model.parameters import MAX_TOML_BYTES

#: Examples per property.
EXAMPLES = int(os.environ.get("ERECTCTL_FUZZ_EXAMPLES", "60"))

SETTINGS = settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(autouse=True)
def tripwire(monkeypatch):
    """Fail any example that gets as far as running a simulation.

    The modules that bind ``simulate`` by name at import (reports.runs, reports.studies,
    analysis.frest, which the frequency report's Section 2b runs) are imported above,
    before any tripwire, and are patched too: imported first inside an example, they
    would keep the tripwire for the rest of the session.
    """
    def tripped(*args, **kwargs):
        raise AssertionError("a hostile input got past the checks and started a run")

    for module, name in ((erectctl.reports, "run_case"),
                         (erectctl.simulation, "simulate_open_loop"),
                         (erectctl.simulation, "simulate"),
                         (erectctl.reports.runs, "simulate"),
                         (erectctl.reports.studies, "simulate"),
                         (erectctl.analysis.frest, "simulate")):
        monkeypatch.setattr(module, name, tripped)


def _run(argv, capsys):
    try:
        status = cli.main(argv)
    except SystemExit as exc:
        status = exc.code
    out, err = capsys.readouterr()
    return status, out, err


def _assert_refused(status, out, err, out_dir):
    assert status == 2, err
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("erectctl") and "error:" in lines[0]
    assert "Traceback" not in err
    assert not out_dir.exists() or list(out_dir.iterdir()) == []


# ---------------------------------------------------------------------------
# Hostile parameter files
# ---------------------------------------------------------------------------

_GROUPS = {name: [f.name for f in dataclasses.fields(getattr(erectctl.Parameters(), name))]
           for name in erectctl.Parameters().as_dict()}

#: TOML values that no field accepts: no number field takes a string, array,
#: table, bool, date or a non-finite or overflowing number, and the one
#: choice field (collision.law) takes only "paper" or "exact".
_BAD_VALUES = st.one_of(
    st.text(max_size=20).filter(lambda s: s not in ("paper", "exact")).map(json.dumps),
    st.sampled_from(["nan", "+nan", "-nan", "inf", "-inf", "true", "false", "[]", "[1.0]",
                     "{}", "{x = 1}", "1979-05-27", "07:32:00", "1979-05-27T07:32:00Z",
                     "1e400", "-1e400", "1" + "0" * 400, "[[1.0]]", "[\"a\", 1]"]),
)

_KEYS = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"]),
                min_size=1, max_size=12)


@st.composite
def _bad_value_file(draw):
    group = draw(st.sampled_from(sorted(_GROUPS)))
    name = draw(st.sampled_from(_GROUPS[group]))
    return f"[{group}]\n{name} = {draw(_BAD_VALUES)}\n".encode()


@st.composite
def _unknown_key_file(draw):
    group = draw(st.sampled_from(sorted(_GROUPS)))
    key = draw(_KEYS.filter(lambda k: k not in _GROUPS[group]))
    return f"[{group}]\n{json.dumps(key)} = 1.0\n".encode()


@st.composite
def _unknown_group_file(draw):
    key = draw(_KEYS.filter(lambda k: k not in _GROUPS))
    return f"[{json.dumps(key)}]\nm = 1.0\n".encode()


@st.composite
def _nested_file(draw):
    depth = draw(st.sampled_from([2, 50, 999, 1500, 20000]))
    kind = draw(st.sampled_from(["array", "table", "inline"]))
    if kind == "array":
        return ("load = " + "[" * depth + "1.0" + "]" * depth + "\n").encode()
    if kind == "inline":
        return ("load = " + "{a = " * depth + "1.0" + "}" * depth + "\n").encode()
    return ("[" + ".".join(["load"] * depth) + "]\nm = 1.0\n").encode()


_BAD_PARAMS = st.one_of(
    st.binary(max_size=200).map(lambda b: b"\xff" + b),             # never UTF-8
    st.binary(max_size=200).map(lambda b: b"[load]\n\x00" + b),     # NUL: never TOML
    st.text(max_size=200).map(lambda t: (t + "\n[[[\n").encode()),  # never TOML
    _bad_value_file(), _unknown_key_file(), _unknown_group_file(), _nested_file(),
    # (each of these is refused for two reasons, so that it stays invalid whichever
    # the parser forgives)
    st.sampled_from([b"# " + b"x" * (MAX_TOML_BYTES + 1), b"\xef\xbb\xbf[load]\nm = -1.0\n",
                     "[load]\nm = \u00a0-1.0\n".encode(), b"[load]\r\nm = -1.0\r"]),
)


@dataclass(frozen=True)
class InputKind:
    """A kind of input file of the command line, for the fuzzer.

    Attributes
    ----------
    hostile : hypothesis strategy
        Contents (bytes) that no valid file of this kind has.
    commands : callable
        ``commands(path, out_dir)`` -> list of argument lists that read the
        file at ``path`` and would write into ``out_dir``.
    """

    hostile: st.SearchStrategy
    commands: Callable


#: Every kind of file the command line reads.
INPUT_FILES = {
    "params": InputKind(
        hostile=_BAD_PARAMS,
        commands=lambda path, out: [
            ["plant", "--open-loop", "--params", path, "--out", out],
            ["simulate", "--params", path, "--out", out],
            ["simulate", "--nominal", path, "--json", "--out", out],
            ["linearize", "--angle", "30", "--params", path],
            ["report", "--params", path, "--out", out],
        ]),
    # the same hostile contents as campaign specs: not UTF-8, not TOML, nested too deeply,
    # too large, or tables a campaign spec does not have ([load], unknown groups)
    "campaign_spec": InputKind(
        hostile=_BAD_PARAMS,
        commands=lambda path, out: [
            ["campaign", path, "--out", out],
            ["campaign", path, "--out", out, "--workers", "1", "--json"],
        ]),
}


@pytest.mark.parametrize("kind", sorted(INPUT_FILES))
def test_hostile_input_files_are_refused(kind, capsys):
    spec = INPUT_FILES[kind]

    @SETTINGS
    @given(content=spec.hostile, which=st.integers(min_value=0, max_value=100))
    def check(content, which):
        with tempfile.TemporaryDirectory() as tmp:
            path = pathlib.Path(tmp) / "input.toml"
            path.write_bytes(content)
            out_dir = pathlib.Path(tmp) / "out"
            commands = spec.commands(str(path), str(out_dir))
            argv = commands[which % len(commands)]
            _assert_refused(*_run(argv, capsys), out_dir)
            assert path.read_bytes() == content          # inputs are never written

    check()


# ---------------------------------------------------------------------------
# Hostile arguments
# ---------------------------------------------------------------------------

def _number(text):
    try:
        return float(text)
    except ValueError:
        return None


def _integer(text):
    try:
        return int(text)
    except ValueError:
        return None


def _not(accepts):
    """Texts that ``accepts`` refuses (the oracle states the documented bound)."""
    def refused(text):
        return not accepts(text)
    return refused


def _duration_ok(text):
    x = _number(text)
    return x is not None and math.isfinite(x) and 0.0 < x <= 600.0


def _volts_ok(text):
    x = _number(text)
    return x is not None and math.isfinite(x) and -1e3 <= x <= 1e3


def _angle_ok(text):
    x = _number(text)
    return x is not None and math.isfinite(x) and 0.0 < x < 90.0


def _positive_ok(text):
    x = _number(text)
    return x is not None and math.isfinite(x) and x > 0.0


_TEXT = st.one_of(
    st.text(max_size=30),
    st.sampled_from(["nan", "inf", "-inf", "1e309", "-1e309", "0", "-0", "-1", "1e9", "601",
                     "1e-400", "", " ", "0x10", "1_000", "\u0663", "\uff11", "1,5", "--",
                     "-" * 3, "1e", "e1", "\u202e5", "\x00", "9" * 400]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers().map(str),
)


def _bad(accepts):
    # a leading "-" would make argparse take the value for an option (also exit 2),
    # fine: still hostile input
    return _TEXT.filter(_not(accepts))


#: (command prefix, option, strategy of refused values)
_OPTIONS = [
    (["plant", "--open-loop"], "--t-final", _bad(_duration_ok)),
    (["plant", "--open-loop"], "--u1", _bad(_volts_ok)),
    (["plant", "--open-loop"], "--u2", _bad(_volts_ok)),
    (["simulate"], "--t-final", _bad(_duration_ok)),
    (["simulate"], "--case", _TEXT.filter(lambda s: _integer(s) not in (1, 2))),
    (["simulate"], "--controller",
     _TEXT.filter(lambda s: s not in erectctl.CONTROLLER_NAMES + ("all",))),
    (["simulate"], "--engine", _TEXT.filter(lambda s: s not in ("compiled", "control"))),
    (["compare"], "--t-final", _bad(_duration_ok)),
    (["compare"], "--engine", _TEXT.filter(lambda s: s not in ("compiled", "control"))),
    (["linearize"], "--angle", _bad(_angle_ok)),
    (["check-gains"], "--k1", _bad(_positive_ok)),
    (["check-gains"], "--kr", _TEXT.filter(lambda s: _number(s) is None
                                           or not math.isfinite(_number(s))
                                           or _number(s) < 0.0)),
    (["report"], "--angles", _TEXT.filter(
        lambda s: not all(_angle_ok(a.strip()) for a in s.split(",")))),
    (["report"], "--controllers", _TEXT.filter(
        lambda s: not all(a.strip() in erectctl.CONTROLLER_NAMES for a in s.split(",")))),
    (["report"], "--t-final", _bad(_duration_ok)),
]

_REQUIRED = {"linearize": ["--angle", "30"]}


@st.composite
def _hostile_argv(draw):
    how = draw(st.sampled_from(["value", "unknown option", "extra word", "no command"]))
    prefix, option, values = draw(st.sampled_from(_OPTIONS))
    base = list(prefix) + (_REQUIRED.get(prefix[0], []) if option != "--angle" else [])
    if how == "value":
        return base + [option, draw(values)]
    if how == "unknown option":
        return base + ["--zz-" + draw(st.text(max_size=10))]
    if how == "extra word":
        return base + [draw(st.text(min_size=1, max_size=10).filter(
            lambda s: not s.startswith("-")))]
    return [draw(st.text(max_size=15).filter(
        lambda s: s not in [c.name for c in cli.COMMANDS] and not s.startswith("-")))]


@SETTINGS
@given(argv=_hostile_argv())
def test_hostile_arguments_are_refused(argv, capsys):
    out_dir = pathlib.Path(tempfile.mkdtemp()) / "out"
    try:
        _assert_refused(*_run(argv + ["--out", str(out_dir)]
                              if argv and argv[0] in ("plant", "simulate", "compare", "report")
                              and "--out" not in argv else argv, capsys), out_dir)
    finally:
        if out_dir.exists():
            os.rmdir(out_dir)
        os.rmdir(out_dir.parent)


@SETTINGS
@given(where=st.sampled_from(["file", "file/child", "dir-in-place"]),
       command=st.sampled_from([["plant", "--open-loop"], ["simulate"], ["simulate", "--json"],
                                ["compare"], ["report"]]))
def test_hostile_output_locations_are_refused(where, command, capsys):
    targets = {"plant": "plant_open_loop.png", "simulate": "case1_inputs.png",
               "compare": "paper_comparison.md", "report": "frequency_domain.html"}
    with tempfile.TemporaryDirectory() as tmp:
        root = pathlib.Path(tmp)
        blocker = root / "file"
        blocker.write_bytes(b"keep")
        if where == "dir-in-place":
            out = root / "out"
            (out / targets[command[0]]).mkdir(parents=True)
        else:
            out = root / where
        before = sorted(p.relative_to(root) for p in root.rglob("*"))
        status, out_text, err = _run(command + ["--out", str(out)], capsys)
        assert status == 2 and out_text == "" and len(err.splitlines()) == 1, err
        assert "Traceback" not in err
        assert sorted(p.relative_to(root) for p in root.rglob("*")) == before
        assert blocker.read_bytes() == b"keep"
