"""Robust digital tuning (erectctl.tune) end to end, on a tiny continuous study.

RISE-TAS on case 1 cut at 2 s of the erection, the load's mass within +-15 %
on 2 samples, 5 trials of TPE over k1 and k_r (about 0.05 s per run): a seed
gives the same trials; a study killed with SIGKILL in the middle of a trial
and resumed has every design once and the same designs as one that ran
through; a Dask LocalCluster gives the same trials as the local pool; the
Lambda constraint excludes exactly the designs whose Lambda is not positive
definite, which are never simulated; gains.toml reads back as the chosen
design; report.html renders in headless Chromium.
"""

import json
import os
import signal
import subprocess
import sys

import pytest

from erectctl import cli
from erectctl.analysis.lyapunov import lyapunov_matrix
from erectctl.controllers.gainfile import GainSet
from erectctl.tune import load_tune_spec, run
from erectctl.tune.evaluate import design_gains
from erectctl.tune.study import complete_trials, feasible, open_study
from helpers import REPO, repo_env

SPEC = """
[tune]
controller = "RISE-TAS"
trials = 5
seed = 11
startup_trials = 3

[design."k1"]
low = 0.02
high = 20.0
log = true

[design."k_r"]
low = 0.0
high = 40.0

[campaign]
cases = [1]
samples = 2
seed = 4
t_final = 2.0

[uncertain."load.m"]
distribution = "uniform"
low = -0.15
high = 0.15
relative = true

[objectives]
tracking_Me = "p95"

[constraints]
lambda_positive = true

[thresholds]
tracking_Me_deg = 0.5
sync_Me_mm = 2.0
"""


def _trials(out):
    """(design index, params, objectives, constraints) of every complete trial."""
    study = open_study(out)
    return [(t.user_attrs["design_index"], t.params, t.user_attrs["objectives"],
             t.user_attrs["constraints"]) for t in complete_trials(study)]


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "tiny.toml"
    path.write_text(SPEC, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def local(spec_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    return run(spec_file, out=out, workers=1, progress=False)


def test_a_seed_reproduces_the_trials(spec_file, local, tmp_path):
    again = run(spec_file, out=tmp_path, workers=2, progress=False, report=False)
    assert _trials(again.out) == _trials(local.out)
    assert [i for i, *_ in _trials(local.out)] == list(range(5))
    other = SPEC.replace("seed = 11", "seed = 12")
    changed = run(other, out=tmp_path / "other", workers=1, progress=False, report=False)
    assert [p for _i, p, *_ in _trials(changed.out)] != [p for _i, p, *_ in _trials(local.out)]


def test_the_lambda_constraint_excludes_exactly_the_designs_it_should(local):
    study = open_study(local.out)
    spec = load_tune_spec(SPEC)
    verdicts = []
    for t in complete_trials(study):
        g = design_gains(spec, t.params).rise
        positive = lyapunov_matrix(k1=g.k1, k2=g.k2, k3=g.k3, k4=g.k4, kr=g.k_r).positive_definite
        verdicts.append(positive)
        assert feasible(t) == positive
        # optuna's own view of the constraint agrees, and an infeasible design is not run
        assert (t.constraints["lambda_positive"] <= 0.0) == positive
        assert ("runs" in t.user_attrs) == positive
    assert any(verdicts) and not all(verdicts), "the tiny study should see both kinds"
    best = local.summary["best"]
    assert best["feasible"] and best["constraints"]["lambda_positive"] < 0.0


def test_gains_toml_reads_back_as_the_chosen_design(local, capsys):
    spec = load_tune_spec(SPEC)
    loaded = GainSet.from_toml(local.out / "gains.toml")
    assert loaded == design_gains(spec, local.summary["best"]["gains"])
    assert loaded.rise.k2 == GainSet().rise.k2               # not a design variable
    status = cli.main(["check-gains", "--gains", str(local.out / "gains.toml"), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and data["positive_definite"]
    assert data["gains"]["k1"] == pytest.approx(loaded.rise.k1)
    assert data["gains"]["kr"] == pytest.approx(loaded.rise.k_r)


def test_summary_has_the_issue_layout(local):
    s = json.loads((local.out / "summary.json").read_text(encoding="utf-8"))
    assert set(s["best"]) >= {"gains", "objectives", "constraints"}
    for key in ("validation", "paper_gains_validation"):
        v = s[key]
        assert v["samples"] == 10 and v["seed"] == 5 and v["runs"] == 10
        assert 0.0 <= v["yield"] <= 1.0
        assert set(v["tracking"]) == set(v["sync"]) == {"p50", "p95", "max"}
        assert v["tracking"]["p50"] <= v["tracking"]["p95"] <= v["tracking"]["max"]
        assert len(v["nominal"]) == 1
        # every held-out run that did not pass failed a named check, and no more of them
        failed = 1.0 - v["yield"]
        assert all(0.0 < share <= failed + 1e-12 for share in v["failed_checks"].values())
        assert (max(v["failed_checks"].values(), default=0.0) > 0.0) == (failed > 0.0)
    # held-out: other samples than the study's (seed 5, not 4), and the paper's gains differ
    assert s["validation"]["tracking"] != s["paper_gains_validation"]["tracking"]


def test_report_renders_in_headless_chromium(local, tmp_path):
    import re

    from test_freqreport import _CHECK_SCRIPT, _chromium, _run_chromium
    exe = _chromium()
    page = tmp_path / "checked.html"
    text = (local.out / "report.html").read_text(encoding="utf-8")
    assert 'alt="pareto"' not in text                  # one objective: no front
    # the importances need 4 trials with a finite objective: a figure, or the reason why not
    n_figures = 4 if 'alt="importances"' in text else 3
    assert n_figures == 4 or "Parameter importances: none (" in text
    page.write_text(text.replace("</body>", _CHECK_SCRIPT + "\n</body>"), encoding="utf-8")
    dom = _run_chromium(exe, "--virtual-time-budget=5000", "--dump-dom", page.as_uri())
    match = re.search(r'<div id="imgcheck">(\d+)/(\d+)</div>', dom.stdout)
    assert match, f"no image check in the DOM (rc {dom.returncode}): {dom.stderr[-500:]}"
    assert int(match.group(1)) == int(match.group(2)) == n_figures


_KILLER = """
import os, signal, sys
from erectctl.tune import run, study
told = []
real = study._evaluate
def evaluate(*args, **kwargs):
    if len(told) == 2:          # the third trial is asked (RUNNING): die in its runs
        os.kill(os.getpid(), signal.SIGKILL)
    return real(*args, **kwargs)
study._evaluate = evaluate
run(sys.argv[1], out=sys.argv[2], workers=1, progress=False,
    on_trial=lambda *a: told.append(a))
"""


def test_resume_after_kill_9_loses_no_trial_and_runs_none_twice(spec_file, local, tmp_path):
    out = tmp_path / "killed"
    child = subprocess.run([sys.executable, "-c", _KILLER, str(spec_file), str(out)],
                           env=repo_env(), capture_output=True, text=True, timeout=300,
                           cwd=REPO)
    assert child.returncode == -signal.SIGKILL, child.stderr[-2000:]
    from optuna.trial import TrialState
    left = open_study(out).get_trials(deepcopy=False)
    assert [t.state for t in left] == [TrialState.COMPLETE] * 2 + [TrialState.RUNNING]
    notes = []
    res = run(spec_file, out=out, workers=1, progress=False, report=False, resume=True,
              on_note=notes.append)
    assert res.computed == 3
    assert any("marked failed" in n for n in notes)
    study = open_study(out)
    trials = study.get_trials(deepcopy=False)
    assert trials[2].state == TrialState.FAIL and study.user_attrs["interrupted_trials"] == [2]
    assert _trials(out) == _trials(local.out)         # the same designs, each once


@pytest.mark.dask_client
def test_a_dask_cluster_gives_the_same_trials(spec_file, local, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as cluster:
        with distributed.Client(cluster) as client:
            res = run(spec_file, out=tmp_path, scheduler=client, progress=False,
                      report=False)
    assert _trials(res.out) == _trials(local.out)
    assert res.summary["validation"] == local.summary["validation"]


def test_cli_refuses_an_existing_study_without_resume(spec_file, local, capsys):
    before = os.stat(local.out / "study.db").st_mtime_ns
    status = cli.main(["tune", str(spec_file), "--out", str(local.out), "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "--resume" in err
    assert os.stat(local.out / "study.db").st_mtime_ns == before


def test_cli_resume_of_a_complete_study_validates_a_picked_trial(spec_file, local, capsys,
                                                                   tmp_path):
    import shutil
    out = tmp_path / "copy"
    shutil.copytree(local.out, out)
    status = cli.main(["tune", str(spec_file), "--out", str(out), "--resume", "--pick", "0",
                       "--json", "--no-progress"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and data["computed"] == 0
    assert data["gains_file"] == "picked" and data["picked"]["trial"] == 0
    assert "picked_validation" in data
    status = cli.main(["tune", str(spec_file), "--out", str(out), "--resume", "--pick", "99",
                       "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2 and "--pick 99" in err and err.count("\n") == 1


def test_cli_refuses_an_unwritable_folder_and_a_bad_spec_before_computing(
        spec_file, tmp_path, capsys, monkeypatch):
    import erectctl.tune

    def no_run(*args, **kwargs):
        raise AssertionError("computed before checking the output location")

    monkeypatch.setattr(erectctl.tune, "run", no_run)
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    status = cli.main(["tune", str(spec_file), "--out", str(blocker / "sub"), "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and str(blocker / "sub") in err
    bad = tmp_path / "bad.toml"
    bad.write_text(SPEC.replace("trials = 5", "trials = 0"), encoding="utf-8")
    status = cli.main(["tune", str(bad), "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "tune.trials" in err
    assert not (tmp_path / "o").exists()


def test_two_objectives_give_a_pareto_front_and_the_choice_is_on_it(tmp_path):
    """NSGA-II on p95 tracking and p95 sync M_e: the front is the feasible trials no other
    feasible trial dominates, and the chosen design is its member of least tracking."""
    from erectctl.tune.study import pareto_front
    from erectctl.tune.validate import chosen_trial
    text = (SPEC.replace('tracking_Me = "p95"', 'tracking_Me = "p95"\nsync_Me = "max"')
            .replace("startup_trials = 3", 'sampler = "nsga2"\npopulation = 3')
            .replace("trials = 5", "trials = 6"))
    res = run(text, out=tmp_path, workers=1, progress=False, report=False)
    study = open_study(tmp_path)
    done = complete_trials(study)
    front = pareto_front(done)
    ok = [t for t in done if feasible(t)]
    assert front and set(res.summary["study"]["pareto"]) == {t.number for t in front}
    for t in ok:
        a = t.user_attrs["objectives"]
        dominated = any(all(x <= y for x, y in zip(o.user_attrs["objectives"], a))
                        and o.user_attrs["objectives"] != a for o in ok)
        assert (t in front) == (not dominated)
    best = chosen_trial(load_tune_spec(text), study)
    assert best in front
    assert best.user_attrs["objectives"][0] == min(t.user_attrs["objectives"][0] for t in front)


def test_cmaes_is_told_the_penalised_objective(tmp_path):
    from erectctl.tune.study import PENALTY
    text = SPEC.replace("startup_trials = 3", 'sampler = "cmaes"').replace("trials = 5",
                                                                          "trials = 4")
    run(text, out=tmp_path, workers=1, progress=False, report=False)
    for t in complete_trials(open_study(tmp_path)):
        violation = sum(max(v, 0.0) for v in t.user_attrs["constraints"])
        raw = t.user_attrs["objectives"][0]
        if violation == 0.0:
            assert t.value == raw
        elif raw == float("inf"):
            assert t.value == PENALTY * (1.0 + violation)
        else:
            assert t.value == pytest.approx(raw + PENALTY * violation)


def test_a_users_controller_is_tuned_by_its_own_parameters(tmp_path):
    """examples/pi_cross_coupling.py's Controller in a spec given as a dict: the design
    variables are its parameters, every run simulates it with the trial's values, and the
    baseline of the validation is the controller with its own parameters."""
    import importlib.util
    path = REPO / "examples" / "pi_cross_coupling.py"
    module_spec = importlib.util.spec_from_file_location("pi_cross_coupling", path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules["pi_cross_coupling"] = module            # the workers unpickle its law
    module_spec.loader.exec_module(module)
    ctrl = module.pi_cross_coupling()
    data = {"tune": {"controller": ctrl, "trials": 2, "seed": 1, "startup_trials": 2},
            "design": {"kP": {"low": 10.0, "high": 100.0, "log": True}},
            "campaign": {"cases": [1], "samples": 2, "seed": 4, "t_final": 2.0},
            "uncertain": {"load.m": {"distribution": "uniform", "low": -0.15, "high": 0.15,
                                     "relative": True}},
            "objectives": {"tracking_Me": "max"}}
    spec = load_tune_spec(data)
    assert spec.campaign.controllers == ("PI-CC",)
    with pytest.raises(Exception, match="not a gain of PI-CC"):
        load_tune_spec(dict(data, design={"k1": {"low": 1.0, "high": 2.0}}))
    res = run(spec, out=tmp_path, workers=1, progress=False, report=False)
    trials = complete_trials(open_study(tmp_path))
    assert len(trials) == 2 and not (tmp_path / "gains.toml").exists()
    # each trial's objective is the largest M_e of its runs with its own kP
    from erectctl import simulate
    from erectctl.campaign.sampling import sample_parameters, sample_values
    from erectctl.controllers.nominal import nominal_parameters
    values = sample_values(spec.campaign)
    base = spec.campaign.base
    for t in trials:
        runs = [simulate(ctrl.replace(kP=t.params["kP"]), 1, t_final=2.0,
                         params=sample_parameters(base, ("load.m",), v),
                         nominal=nominal_parameters(base)) for v in values]
        assert t.user_attrs["objectives"][0] == max(r.tracking.Me for r in runs)
    assert res.summary["tune"]["parameters"]["kP"] == 40.0


def _complete_count(db):
    """Complete trials in the study file ``db``, read only (optuna's own storage would
    create its tables, racing the child that is creating them)."""
    import sqlite3
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0) as con:
            return con.execute("SELECT count(*) FROM trials WHERE state = 'COMPLETE'"
                               ).fetchone()[0]
    except sqlite3.Error:                # not yet created, or locked by the writer
        return 0


def test_ctrl_c_stops_the_study_with_one_line_and_keeps_its_trials(spec_file, local, tmp_path):
    import time

    from optuna.trial import TrialState
    out = tmp_path / "stopped"
    child = subprocess.Popen([sys.executable, "-m", "erectctl", "tune", str(spec_file),
                              "--out", str(out), "--workers", "1", "--no-progress"],
                             env=repo_env(), cwd=REPO, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and child.poll() is None:
            if _complete_count(out / "study.db"):
                break
            time.sleep(0.2)
        child.send_signal(signal.SIGINT)
        _stdout, stderr = child.communicate(timeout=120)
    finally:
        child.kill()
    assert child.returncode == 130, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted" in lines[0] and "--resume" in lines[0], stderr
    states = [t.state for t in open_study(out).get_trials(deepcopy=False)]
    assert TrialState.COMPLETE in states
    # the trial in progress is failed at once (or, where the interrupt broke the storage
    # connection, on resume): the resumed study has every design once, as one run through
    run(spec_file, out=out, workers=1, progress=False, report=False, resume=True)
    assert _trials(out) == _trials(local.out)


def test_one_writer_per_folder(spec_file, tmp_path, capsys):
    from erectctl._io import FolderLock, FolderLockedError
    out = tmp_path / "held"
    with FolderLock(out, command="another tune"):
        with pytest.raises(FolderLockedError, match="another tune"):
            run(spec_file, out=out, workers=1, progress=False)
        status = cli.main(["tune", str(spec_file), "--out", str(out), "--no-progress"])
        err = capsys.readouterr().err
        assert status == 2 and err.count("\n") == 1 and "another tune" in err
    assert not (out / "study.db").exists()


def test_the_trials_run_at_search_rtol_and_the_validation_at_the_default(tmp_path):
    """tune.search_rtol reaches every run of a trial (its objective is the largest M_e of
    simulate at that rtol, not at the default) and no validation run (the held-out and
    nominal M_e are simulate's at the compiled engine's default rtol)."""
    from erectctl import simulate
    from erectctl.campaign.sampling import sample_parameters, sample_values
    from erectctl.controllers.nominal import nominal_parameters
    from erectctl.simulation.closed_loop import COMPILED_RTOL
    from erectctl.tune.validate import held_out_campaign
    text = (SPEC.replace("startup_trials = 3", "search_rtol = 1e-2")
            .replace("trials = 5", "trials = 2").replace('tracking_Me = "p95"',
                                                         'tracking_Me = "max"'))
    res = run(text, out=tmp_path, workers=1, progress=False, report=False)
    spec = load_tune_spec(text)
    assert spec.search_rtol == res.summary["tune"]["search_rtol"] == 1e-2
    assert res.summary["validation"]["rtol"] == COMPILED_RTOL == 1e-6
    base = spec.campaign.base
    names = spec.campaign.parameter_names

    def largest(gains, values, **kwargs):
        return max(simulate("RISE-TAS", 1, t_final=2.0, gains=gains,
                            params=sample_parameters(base, names, v),
                            nominal=nominal_parameters(base), **kwargs).tracking.Me
                   for v in values)

    values = sample_values(spec.campaign)
    ran = [t for t in complete_trials(open_study(tmp_path)) if "runs" in t.user_attrs]
    assert ran, "a trial that passed Lambda should have run"
    for t in ran:
        gains = design_gains(spec, t.params)
        searched = largest(gains, values, rtol=1e-2)
        assert t.user_attrs["objectives"][0] == searched
        assert searched != largest(gains, values)           # the tolerance shows
    best = design_gains(spec, res.summary["best"]["gains"])
    held = sample_values(held_out_campaign(spec))
    assert res.summary["validation"]["tracking"]["max"] == largest(best, held)
    assert res.summary["validation"]["tracking"]["max"] != largest(best, held, rtol=1e-2)
    nominal = simulate("RISE-TAS", 1, t_final=2.0, gains=best, params=base,
                       nominal=nominal_parameters(base)).tracking.Me
    assert res.summary["validation"]["nominal"][0]["tracking_Me"] == nominal


def test_an_option_is_tuned_by_choice_and_passes_counts_the_thresholds(tmp_path):
    """A categorical design variable (``collision``, an option of erectctl.Gains) beside a
    number: every trial's runs use the chosen option (its objective is simulate's with that
    option), the trials see every choice, gains.toml and the reports carry the option by
    name; ``passes`` is the bound minus the share of a trial's runs that meet every
    threshold."""
    from erectctl import simulate
    from erectctl.campaign.sampling import sample_parameters, sample_values
    from erectctl.controllers.nominal import nominal_parameters
    text = (SPEC.replace("trials = 5", "trials = 6")
            .replace("lambda_positive = true", "lambda_positive = true\npasses = 0.5")
            .replace('[design."k_r"]', '[design."collision"]\nchoices = ["off", "full"]\n\n'
                                       '[design."k_r"]')
            .replace('tracking_Me = "p95"', 'tracking_Me = "max"'))
    res = run(text, out=tmp_path, workers=1, progress=False)
    spec = load_tune_spec(text)
    assert [d.choices for d in spec.design if d.name == "collision"] == [("off", "full")]
    base = spec.campaign.base
    values = sample_values(spec.campaign)
    trials = complete_trials(open_study(tmp_path))
    assert {t.params["collision"] for t in trials} == {"off", "full"}
    ran = [t for t in trials if "runs" in t.user_attrs]
    assert len({t.params["collision"] for t in ran}) == 2, "both options should have run"
    thresholds = spec.campaign.thresholds
    for t in ran:
        gains = design_gains(spec, t.params)
        assert gains.rise.collision.value == t.params["collision"]
        results = [simulate("RISE-TAS", 1, t_final=2.0, gains=gains,
                            params=sample_parameters(base, spec.campaign.parameter_names, v),
                            nominal=nominal_parameters(base)) for v in values]
        assert t.user_attrs["objectives"][0] == max(r.tracking.Me for r in results)
        passed = sum(1 for r in results if r.ok and r.tracking.Me <= thresholds.tracking_Me_deg
                     and r.sync.Me <= thresholds.sync_Me_mm)
        assert t.user_attrs["passed"] == passed
        names = t.user_attrs["constraint_names"]
        assert t.user_attrs["constraints"][names.index("passes")] == pytest.approx(
            0.5 - passed / len(results))
    best = res.summary["best"]
    assert best["gains"]["collision"] in ("off", "full")
    loaded = GainSet.from_toml(tmp_path / "gains.toml")
    assert loaded.rise.collision.value == best["gains"]["collision"]
    assert loaded == design_gains(spec, best["gains"])
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "`collision` in {off, full}" in html or "collision</code> in {off, full}" in html
    assert f"<td>{best['gains']['collision']}</td>" in html
