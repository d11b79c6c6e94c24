"""A user's controller from the command line, in a campaign and from numba's disk cache.

* ``--controller FILE.py:OBJ`` (and ``package.module:OBJ``) runs the user's
  :class:`erectctl.Controller` in ``simulate`` (the very numbers of
  :func:`erectctl.simulate` in-process) and ``linearize``; ``check-gains``
  refuses it with the reason (``frest`` and ``report``:
  tests/test_user_controller_reports.py); every bad reference (a file that
  fails to import, a missing file or name, an object that is not a
  Controller) is one line on stderr and status 2, in a fresh process.
* a controller without a hold state gets the linear analysis' refusal
  naming ``hold_state`` (tests/test_user_controller_reports.py);
* a campaign spec names a user controller by a path relative to the spec;
  the Dask workers (other processes) import it themselves and give the
  rows of the local pool bit for bit;
* the second process that runs the same user law compiles nothing (the
  generated loop module of :mod:`erectctl.simulation.userlaws`), and an
  edit of the law's file gives a new loop module (never the old code).
"""

import json
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

import erectctl
from erectctl import ParameterError
from erectctl.controllers.reference import load_controller
from helpers import REPO, repo_env, run_cli

EXAMPLE = REPO / "examples" / "pi_cross_coupling.py"
REF = f"{EXAMPLE}:PI_CC"


def _cli(argv, cwd, env=None, timeout=900):
    """``python -m erectctl argv`` in a fresh process: (status, stdout, stderr)."""
    proc = subprocess.run([sys.executable, "-m", "erectctl"] + argv, cwd=cwd,
                          env=env or repo_env(), capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.fixture(scope="module")
def ctrl():
    return load_controller(REF)


def test_simulate_runs_the_example_from_the_command_line(ctrl, tmp_path):
    """The command of issue 21 (relative path from the checkout) gives the in-process run."""
    status, out, err = _cli(["simulate", "--controller", "examples/pi_cross_coupling.py:PI_CC",
                             "--case", "1", "--json"], cwd=REPO)
    assert status == 0, err
    rep = json.loads(out)
    assert rep["case"] == 1 and rep["ok"] is True and len(rep["results"]) == 1
    got = rep["results"][0]
    assert got["controller"] == "PI-CC"
    res = erectctl.simulate(ctrl, 1)
    assert got["tracking"]["Me"] == res.tracking.Me
    assert got["sync"]["Me"] == res.sync.Me
    # the PI law erects the load (it lifts and reaches the end angle) with degree-level error
    kinds = [e["kind"] for e in got["events"]]
    assert "lift_off" in kinds and "end_angle" in kinds
    assert 0.1 < got["tracking"]["Me"] < 5.0


_BAD = {
    "syntax": ("def broken(:\n", "bad.py:CTRL", ["importing", "bad.py", "SyntaxError",
                                                  "line 1"]),
    "raises": ("raise RuntimeError('no pump here')\n", "bad.py:CTRL",
               ["importing", "RuntimeError: no pump here"]),
    "missing_name": ("X = 1\n", "bad.py:CTRL", ["has no name 'CTRL'", "no erectctl.Controller"]),
    "not_a_controller": ("def CTRL():\n    return 1\n", "bad.py:CTRL",
                         ["'CTRL'", "is a function", "not an erectctl.Controller"]),
    "a_number": ("CTRL = 3.0\n", "bad.py:CTRL", ["is a float", "not an erectctl.Controller"]),
    "missing_file": (None, "nowhere.py:CTRL", ["nowhere.py", "no such file"]),
    "missing_module": (None, "no_such_package.laws:CTRL", ["no module named 'no_such_package'"]),
}


@pytest.mark.parametrize("case", sorted(_BAD))
def test_a_bad_reference_is_one_line_and_status_2(case, tmp_path):
    source, ref, words = _BAD[case]
    if source is not None:
        (tmp_path / "bad.py").write_text(source)
    status, out, err = _cli(["simulate", "--controller", ref, "--case", "1", "--json"],
                            cwd=tmp_path)
    assert status == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("erectctl: error: --controller: ")
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert out == ""


def test_bad_reference_in_linearize_is_status_2(tmp_path, capsys):
    (tmp_path / "bad.py").write_text("X = 1\n")
    status, out, err = run_cli(["linearize", "--angle", "30", "--controller",
                                f"{tmp_path / 'bad.py'}:CTRL"], capsys)
    assert status == 2 and "has no name 'CTRL'" in err and len(err.strip().splitlines()) == 1


def test_an_unknown_name_without_colon_is_an_argument_error(capsys):
    status, _out, err = run_cli(["simulate", "--controller", "RISE"], capsys)
    assert status == 2 and "FILE.py:OBJ" in err


def test_linearize_gives_the_margins_of_the_user_loop(ctrl, capsys):
    status, out, err = run_cli(["linearize", "--angle", "30", "--controller", REF, "--json"],
                               capsys)
    assert status == 0, err
    rep = json.loads(out)
    assert rep["controller"] == "PI-CC"
    from erectctl.analysis.frequency import margins_table
    rows = {r["loop"]: r for r in margins_table([30.0], ctrl, as_frame=False)}
    m = rep["margins"]
    assert m["closed_loop_stable"] is True
    for loop in ("u1", "u2", "common", "differential"):
        assert m["loops"][loop]["gain_margin_db"] == pytest.approx(rows[loop]["gain_margin_db"])
        assert m["loops"][loop]["phase_margin_deg"] > 0.0       # a stable, phase-positive loop
    # the PI law's integrators: two poles at the origin of the loop broken at the input
    poles = np.array([complex(*p) for p in rep["poles"]])
    assert np.count_nonzero(np.abs(poles) < 1e-6) >= 2


def test_check_gains_says_where_it_does_not_apply(capsys):
    status, _out, err = run_cli(["check-gains", "--controller", REF], capsys)
    assert status == 2 and "does not apply" in err and "erectctl linearize" in err
    status, _out, err = run_cli(["check-gains", "--controller", "PID-CC"], capsys)
    assert status == 2 and "does not apply to PID-CC" in err
    status, out, _err = run_cli(["check-gains", "--controller", "RISE-TAS", "--json"], capsys)
    assert status == 0 and json.loads(out)["positive_definite"] is True


def test_simulate_refuses_paper_options_for_a_user_controller(capsys, tmp_path):
    gains = tmp_path / "g.toml"
    assert run_cli(["gains", "--write", str(gains)], capsys)[0] == 0
    status, _out, err = run_cli(["simulate", "--controller", REF, "--gains", str(gains),
                                 "--json"], capsys)
    assert status == 2 and "--gains is for the paper's controllers" in err


def test_a_module_reference_and_a_paper_name(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE.parent))
    assert load_controller("pi_cross_coupling:PI_CC").name == "PI-CC"
    assert load_controller("RISE-TAS") == "RISE-TAS"
    with pytest.raises(ParameterError, match="unknown controller 'PI'"):
        load_controller("PI")


# -- campaigns -----------------------------------------------------------------------

def _campaign_spec(folder):
    """A spec beside a copy of the example, which it names by a relative path."""
    shutil.copy(EXAMPLE, folder / "pi_cc.py")
    (folder / "spec.toml").write_text(textwrap.dedent("""
        [campaign]
        controllers = ["PID-CC", "pi_cc.py:PI_CC"]
        cases = [1]
        samples = 2
        seed = 3
        t_final = 2.0
        chunk = 1

        [uncertain."load.m"]
        distribution = "uniform"
        low = -0.15
        high = 0.15
        relative = true
        """))
    return folder / "spec.toml"


@pytest.mark.dask_client
def test_campaign_workers_import_the_user_controller(tmp_path, monkeypatch):
    """Dask workers (other processes, spawned: nothing inherited) import the user's file
    themselves and give the runs this process gives."""
    distributed = pytest.importorskip("distributed")
    from erectctl.campaign import load_spec, run
    from erectctl.campaign.worker import run_chunk
    spec = load_spec(_campaign_spec(tmp_path))
    monkeypatch.chdir(REPO)                 # not the spec's folder: the path is the spec's
    assert spec.controllers == ("PID-CC", "pi_cc.py:PI_CC")
    assert spec.controller("pi_cc.py:PI_CC").name == "PI-CC"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as cluster:
        with distributed.Client(cluster) as client:
            dask = run(spec, tmp_path / "dask", scheduler=client, progress=False,
                       report=False)
    rows = dask.table[dask.table["controller"] == "pi_cc.py:PI_CC"]
    assert len(rows) == 2 and (rows["error"] == "").all(), rows["error"].tolist()
    assert (dask.table["ok"]).all()
    # the rows of the same tasks run here, in this process
    from erectctl.campaign.sampling import sample_values
    values = sample_values(spec)
    items = [(i, task, values[task.sample]) for i, task in enumerate(spec.tasks())]
    here = pd.DataFrame(run_chunk(spec, items))[list(dask.table.columns)]
    pd.testing.assert_frame_equal(dask.table.drop(columns=["wall_s"]).reset_index(drop=True),
                                  here.drop(columns=["wall_s"]), check_exact=True,
                                  check_dtype=False)


def test_campaign_spec_refuses_a_bad_user_controller(tmp_path):
    from erectctl.campaign import load_spec
    path = _campaign_spec(tmp_path)
    path.write_text(path.read_text().replace("pi_cc.py:PI_CC", "pi_cc.py:NOPE"))
    with pytest.raises(ParameterError, match=r"campaign.controllers.*has no name 'NOPE'"):
        load_spec(path)
    status, _out, err = _cli(["campaign", str(path), "--out", str(tmp_path / "out")],
                             cwd=tmp_path)
    assert status == 2 and len(err.strip().splitlines()) == 1 and "NOPE" in err


def test_campaign_fingerprint_follows_the_user_controller(tmp_path):
    from erectctl.campaign import load_spec
    path = _campaign_spec(tmp_path)
    before = load_spec(path).fingerprint()
    law = tmp_path / "pi_cc.py"
    law.write_text(law.read_text().replace("kP=40.0", "kP=45.0"))
    assert load_spec(path).fingerprint() != before


# -- compiled once per machine -------------------------------------------------------

_CACHE_SCRIPT = """
import json, sys
from erectctl import _jit, simulate
from erectctl.controllers.reference import load_controller
from erectctl.simulation import cvode, userlaws
ctrl = load_controller(sys.argv[1])
a = simulate(ctrl, 1, t_final=0.5)
b = simulate(ctrl, 1, t_final=0.5, sample_time=1e-3)
module = userlaws.loop_module(ctrl.law)
used = [d for d in _jit.dispatchers() if d.signatures]
print(json.dumps({
    "compiled": sum(sum(d.stats.cache_misses.values()) for d in used),
    "loaded": sum(sum(d.stats.cache_hits.values()) for d in used),
    "loop": {name: sum(getattr(module, name).stats.cache_hits.values())
             for name in ("series", "sampled")},
    "rhs_cfunc_hits": cvode.rhs_cfunc(module.rhs).cache_hits,
    "module": module.__file__, "Me": [a.tracking.Me, b.tracking.Me]}))
"""


def _seed_package_cache(cache):
    """Copy this checkout's compiled code into the child cache ``cache`` (numba's layout for
    ``NUMBA_CACHE_DIR``), so that the first child compiles only the user's law and loop."""
    from erectctl import _jit
    for pycache in (REPO / "erectctl").rglob("__pycache__"):
        target = cache / _jit._subpath(str(pycache.parent))
        for f in pycache.iterdir():
            if f.suffix in (".nbi", ".nbc"):
                target.mkdir(parents=True, exist_ok=True)
                shutil.copy2(f, target / f.name)


def _child(ref, cache, cwd):
    out = subprocess.run([sys.executable, "-c", _CACHE_SCRIPT, ref], cwd=cwd,
                         env=repo_env(cache_dir=cache), capture_output=True, text=True,
                         timeout=900, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_second_process_compiles_nothing_for_a_user_controller(tmp_path):
    erectctl.simulate("PID-CC", 1, t_final=0.05)               # the session's package cache
    erectctl.simulate("PID-CC", 1, t_final=0.05, sample_time=1e-3)
    cache = tmp_path / "cache"
    _seed_package_cache(cache)
    law = tmp_path / "user" / "pi_cc.py"
    law.parent.mkdir()
    shutil.copy(EXAMPLE, law)
    first = _child(f"{law}:PI_CC", cache, tmp_path)
    second = _child(f"{law}:PI_CC", cache, tmp_path)
    assert first["compiled"] > 0                               # the user's law and loop
    assert second["compiled"] == 0, second
    assert min(second["loop"].values()) >= 1 and second["rhs_cfunc_hits"] >= 1, second
    assert second["module"] == first["module"] and second["Me"] == first["Me"]
    assert str(cache) in first["module"]                       # NUMBA_CACHE_DIR's layering


def test_an_edit_of_the_law_file_is_a_new_loop_key(tmp_path):
    """The generated loop module is keyed by the law's file: an edit never loads old code."""
    from erectctl.simulation import userlaws
    law = tmp_path / "pi_cc.py"
    shutil.copy(EXAMPLE, law)
    ctrl = load_controller(f"{law}:PI_CC")
    key = userlaws.loop_key(ctrl.law)
    assert key == userlaws.loop_key(ctrl.law)                 # stable for the same file
    law.write_text(law.read_text() + "\n# an edit\n")
    assert userlaws.loop_key(ctrl.law) != key


def test_the_command_line_copy_of_the_lambda_controllers_is_the_campaigns():
    from erectctl.campaign.worker import LAMBDA_CONTROLLERS
    from erectctl.cli.analysis import LAMBDA_CHOICES
    assert LAMBDA_CHOICES == LAMBDA_CONTROLLERS
