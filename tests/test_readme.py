"""The README's examples work as written.

Every ```python block of README.md is executed (from a file, as a user
would run it) and every simulation it runs must be ok; every ``erectctl``
command line of its ```sh blocks names a subcommand whose ``--help``
answers and lists each option the line shows.  The README's test command is the
one ``.ci/run`` runs.
"""

import re
import runpy

import pytest

import erectctl
from erectctl import cli
from erectctl.simulation import SimulationResult
from helpers import REPO

README = REPO / "README.md"
_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def _blocks(language):
    return [m.group(2) for m in _FENCE.finditer(README.read_text(encoding="utf-8"))
            if m.group(1) == language]


def _command_lines():
    """Each ``erectctl ...`` command of the sh blocks (after ``&&``/``|``, comments cut)."""
    lines = []
    for block in _blocks("sh"):
        for line in block.splitlines():
            line = line.split("#", 1)[0]
            for part in re.split(r"&&|\|\||;", line):
                part = part.strip()
                if part.startswith("erectctl "):
                    lines.append(part)
    return lines


def test_the_readme_has_examples():
    assert _blocks("python"), "no ```python block in README.md"
    assert len(_command_lines()) >= 10


@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_python_example_runs_and_its_simulations_are_ok(index, tmp_path, monkeypatch, capsys):
    results = []
    simulate = erectctl.simulate

    def recorded(*args, **kwargs):
        res = simulate(*args, **kwargs)
        results.append(res)
        return res

    monkeypatch.setattr(erectctl, "simulate", recorded)
    monkeypatch.chdir(tmp_path)                        # whatever it writes stays here
    script = tmp_path / f"readme_example_{index}.py"
    script.write_text(_blocks("python")[index], encoding="utf-8")
    scope = runpy.run_path(str(script), run_name="__main__")
    capsys.readouterr()
    for res in results:
        assert isinstance(res, SimulationResult)
        assert res.ok, (res.controller, res.case, [w.message for w in res.warnings if w.fatal])
        assert res.tracking.Me < 5.0, (res.controller, res.tracking)   # deg, never lost
        assert abs(res.signals["theta"][-1] - res.signals["x1d"][-1]) < 0.01   # rad: erected
    own = [v for v in scope.values() if isinstance(v, erectctl.Controller)]
    for ctrl in own:                                    # a user's controller is run, and ok
        assert any(r.controller == ctrl.name for r in results), ctrl.name


@pytest.mark.parametrize("line", _command_lines())
def test_shell_command_names_a_subcommand_and_its_options(line, capsys):
    words = line.split()
    name = words[1]
    try:
        status = cli.main([name, "--help"])
    except SystemExit as exc:
        status = exc.code
    out, _err = capsys.readouterr()
    assert status == 0, line
    for option in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", line):
        assert option in out, f"{line}: {option} is not an option of 'erectctl {name}'"


def test_ci_runs_the_readme_s_test_command():
    """``.ci/run`` runs exactly the ``python -m pytest ...`` of the README's first lines
    (its options: pytest-xdist's workers and their distribution)."""
    readme = [part.strip() for line in _blocks("sh")[0].splitlines()
              for part in line.split("&&") if part.strip().startswith("python -m pytest")]
    assert len(readme) == 1, readme
    ci = re.findall(r"^(python -m pytest[^<|\n]*?)\s*</dev/null",
                    (REPO / ".ci" / "run").read_text(encoding="utf-8"), re.M)
    assert ci == readme
