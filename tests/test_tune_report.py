"""reports/tuning.md (erectctl.reports.tuning, erectctl tune-report) on two tiny studies.

Two continuous RISE-TAS studies made here (case 1 cut at 2 s, the load's mass
within +-15 %, 3 trials): one on 2 samples with a tracking threshold of
0.01 deg, which some held-out runs miss; one on 3 samples whose pump
saturation constraint (a share of 0) no design can meet.  The report's
numbers are the summaries'; the share of held-out runs it names as failing
the tracking threshold is the share of the held-out runs, simulated here
again, whose tracking M_e exceeds it; the verdict follows the 95 % target;
different budgets are said to make the comparison unfair; a study no trial
of which was feasible names the constraint that none met.  The committed
reports/tuning.md is what the command writes from the committed studies, and
each committed study's report.html shows every figure in headless Chromium.
"""

import json
import os
import pathlib

import pytest

from erectctl import cli
from erectctl.errors import ParameterError
from erectctl.reports.tuning import (YIELD_TARGET, build_tuning_report, load_study,
                                     tuning_numbers, write_tuning_report)
from erectctl.tune import load_tune_spec, run
from erectctl.tune.evaluate import design_gains

SPEC = """
[tune]
controller = "RISE-TAS"
trials = 3
seed = 11
startup_trials = 3

[design."k1"]
low = 0.5
high = 20.0
log = true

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
tracking_Me_deg = 0.01
sync_Me_mm = 2.0
"""

SATURATED = (SPEC.replace("samples = 2", "samples = 3")
             .replace("lambda_positive = true", "lambda_positive = true\npump_saturation = 0.0"))


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    root = tmp_path_factory.mktemp("studies")
    for name, text in (("tight", SPEC), ("saturated", SATURATED)):
        run(text, out=root / name, workers=1, progress=False, report=False)
    return root


def test_the_numbers_are_the_summaries_and_the_failing_share_is_the_held_out_runs(studies):
    from erectctl import simulate
    from erectctl.campaign.sampling import sample_parameters, sample_values
    from erectctl.controllers.nominal import nominal_parameters
    from erectctl.tune.validate import held_out_campaign
    numbers = tuning_numbers([load_study(studies / "tight")])
    st = numbers["studies"][0]
    summary = json.loads((studies / "tight" / "summary.json").read_text(encoding="utf-8"))
    for key, row in (("validation", st["tuned"]), ("paper_gains_validation", st["paper"])):
        v = summary[key]
        assert row["yield"] == v["yield"] and row["runs"] == v["runs"] == 10
        assert row["tracking"] == v["tracking"] and row["sync"] == v["sync"]
    assert st["budget"]["trials"] == 3 and st["budget"]["samples"] == 2
    assert st["budget"]["held_out"] == 10 and st["budget"]["validation_rtol"] == 1e-6
    # the held-out runs of the tuned design, again: the share above 0.01 deg
    spec = load_tune_spec(SPEC)
    base = spec.campaign.base
    gains = design_gains(spec, summary["best"]["gains"])
    tracking = [simulate("RISE-TAS", 1, t_final=2.0, gains=gains, nominal=nominal_parameters(base),
                         params=sample_parameters(base, spec.campaign.parameter_names, v)
                         ).tracking.Me for v in sample_values(held_out_campaign(spec))]
    above = sum(1 for m in tracking if m > 0.01) / len(tracking)
    assert 0.0 < above < 1.0, "the threshold should split the held-out runs"
    failing = {f["check"]: f["share"] for f in st["verdict"]["failing"]}
    assert failing["tracking_Me_deg"] == pytest.approx(above)
    assert st["tuned"]["yield"] == pytest.approx(1.0 - above)   # sync is far below 2 mm
    assert st["verdict"]["meets"] == (st["tuned"]["yield"] >= YIELD_TARGET) is False
    assert st["verdict"]["gain"] == pytest.approx(st["tuned"]["yield"] - st["paper"]["yield"])
    assert numbers["fails"] == ["RISE-TAS"] and numbers["meets"] == []


def test_the_text_is_computed_from_the_numbers(studies):
    numbers = tuning_numbers([load_study(studies / "tight")])
    st = numbers["studies"][0]
    from erectctl.reports.document import render_markdown
    text = render_markdown(build_tuning_report(numbers), "figures")
    tuned = st["tuned"]
    assert f"{100 * tuned['yield']:.1f} % ({tuned['passed']}/{tuned['runs']})" in text
    share = st["verdict"]["failing"][0]["share"]
    assert f"tracking M_e above 0.01 deg in {100 * share:.1f} %" in text
    assert "**misses** the target of 95.0 %" in text
    assert "The same budget for every study: 3 trials x 2 samples (TPE)" in text
    assert "tracking M_e at most 0.01 deg, sync M_e at most 2 mm" in text
    # a target the numbers meet reads as met
    met = dict(numbers, studies=[dict(st, verdict=dict(st["verdict"], meets=True))])
    assert "meets the target" in render_markdown(build_tuning_report(met), "figures")


def test_different_budgets_and_an_infeasible_study_are_said(studies):
    numbers = tuning_numbers([load_study(studies / "tight"), load_study(studies / "saturated")])
    assert not numbers["equal_budgets"]
    sat = numbers["studies"][1]
    assert sat["search"]["feasible"] == 0
    assert sat["search"]["constraints"]["pump_saturation"] == 1.0
    from erectctl.reports.document import render_markdown
    text = render_markdown(build_tuning_report(numbers), "figures")
    assert "**The budgets differ**, so the comparison is not fair" in text
    assert sat["search"]["least"]["pump_saturation"] > 0.0
    assert ('No design tried met "pump saturation share" on the study\'s 3 samples: in this '
            'search space and budget, that constraint is what the target runs into') in text


def test_cli_writes_the_report_and_refuses_a_folder_without_a_study(studies, tmp_path,
                                                                     capsys):
    out = tmp_path / "tuning.md"
    assert cli.main(["tune-report", str(studies / "tight"), "--out", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    assert text == write_tuning_report([studies / "tight"], tmp_path / "again.md").read_text(
        encoding="utf-8")
    assert text.startswith("# Tuned controllers") and text.endswith(".\n")
    capsys.readouterr()
    empty = tmp_path / "empty"
    empty.mkdir()
    stale = tmp_path / "stale.md"
    assert cli.main(["tune-report", str(empty), "--out", str(stale)]) == 2
    err = capsys.readouterr().err
    assert "no summary.json" in err and len(err.strip().splitlines()) == 1
    assert not stale.exists()
    with pytest.raises(ParameterError, match="no study folder"):
        write_tuning_report([], stale)


COMMITTED = ("pid_cc", "rise_tas", "rise_nn_tas")


def test_the_committed_report_is_what_tune_report_writes_from_the_committed_studies(tmp_path):
    """reports/tuning.md is generated, never edited: regenerated from reports/tunes/* it is
    the same, and it judges the studies of tunes/*.toml (their fingerprints)."""
    from helpers import REPO
    folders = [REPO / "reports" / "tunes" / name for name in COMMITTED]
    for name, folder in zip(COMMITTED, folders):
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        spec = load_tune_spec(REPO / "tunes" / f"{name}.toml")
        assert summary["tune"]["fingerprint"] == spec.fingerprint(), name
        assert summary["study"]["complete"] == spec.trials, name
    again = write_tuning_report(folders, tmp_path / "tuning.md")
    # the links are relative to the report's folder: written beside it, they read the same
    committed = (REPO / "reports" / "tuning.md").read_text(encoding="utf-8")
    text = again.read_text(encoding="utf-8").replace(
        str(pathlib.Path(os.path.relpath(REPO / "reports", tmp_path)).as_posix()) + "/", "")
    assert text == committed
    # the RISE studies tune one thrust gain for both cylinders: the gain file has k4 = k3
    for name in ("rise_tas", "rise_nn_tas"):
        from erectctl.controllers.gainfile import GainSet
        gains = GainSet.from_toml(REPO / "reports" / "tunes" / name / "gains.toml").rise
        assert gains.k4 == gains.k3
        assert f"k3 = k4 = {gains.k3:.4g}" in committed


@pytest.mark.parametrize("name", COMMITTED)
def test_the_committed_study_reports_render_in_headless_chromium(name, tmp_path):
    import re

    from helpers import REPO
    from test_freqreport import _CHECK_SCRIPT, _chromium, _run_chromium
    exe = _chromium()
    text = (REPO / "reports" / "tunes" / name / "report.html").read_text(encoding="utf-8")
    n_images = text.count("<img ")
    assert n_images >= 4                    # history, front, distributions, Bode at least
    page = tmp_path / "checked.html"
    page.write_text(text.replace("</body>", _CHECK_SCRIPT + "\n</body>"), encoding="utf-8")
    dom = _run_chromium(exe, "--virtual-time-budget=5000", "--dump-dom", page.as_uri())
    match = re.search(r'<div id="imgcheck">(\d+)/(\d+)</div>', dom.stdout)
    assert match, f"no image check in the DOM (rc {dom.returncode}): {dom.stderr[-500:]}"
    assert int(match.group(1)) == int(match.group(2)) == n_images


def test_the_tradeoff_counts_the_trials_that_meet_each_threshold_alone():
    """Over the simulated trials that met every constraint but ``passes``: those within
    the tracking threshold and their least sync objective, the other way round, and the
    verdict's sentence says the two conflict only when no trial met both."""
    from erectctl.reports.tuning import _tradeoff, _tradeoff_text
    summary = {"tune": {"objectives": [{"metric": "tracking_Me", "statistic": "p95"},
                                       {"metric": "sync_Me", "statistic": "max"}]}}
    thresholds = {"tracking_Me_deg": 0.5, "sync_Me_mm": 2.0}

    def trial(tr, sy, relief=0.0, passes=0.5, simulated=True):
        return {"objectives": [tr, sy], "simulated": simulated,
                "constraints": {"relief_open": relief, "passes": passes}}

    trials = [trial(0.4, 3.1), trial(0.3, 4.0), trial(1.1, 1.5), trial(0.9, 1.9),
              trial(0.1, 0.5, relief=0.2),                      # another constraint missed
              trial(0.1, 0.5, simulated=False)]
    trade = _tradeoff(summary, trials, thresholds)
    assert trade == {"trials": 4, "statistics": {"tracking_Me": "p95", "sync_Me": "max"},
                     "tracking_ok": 2, "sync_at_least": 3.1, "sync_ok": 2,
                     "tracking_at_least": 0.9, "both": 0}
    text = _tradeoff_text(trade, thresholds)
    assert "2 had a p95 tracking M_e within 0.5 deg, with a max sync M_e of 3.1 mm" in text
    assert "2 had a max sync M_e within 2 mm, with a p95 tracking M_e of 0.9 deg" in text
    assert "no design met the two thresholds together" in text
    both = _tradeoff(summary, trials + [trial(0.45, 1.8)], thresholds)
    assert both["both"] == 1 and "1 met both" in _tradeoff_text(both, thresholds)
    assert _tradeoff({"tune": {"objectives": summary["tune"]["objectives"][:1]}}, trials,
                     thresholds) is None
