"""A user's controller in ``erectctl frest`` and ``erectctl report`` (issue 21, part 4).

* the frequency response measured on the nonlinear loop with the example's
  PI-CC agrees with the linear model of its loop at a small injection,
  wherever the coherence is high: the criterion of issue 19 that
  tests/test_frest.py applies to RISE-TAS and PID-CC
  (:func:`erectctl.reports.frequency_estimates.agreement`), in Python and
  through ``erectctl frest --controller FILE.py:OBJ --json``;
* a user's controller that frest cannot take (no state at the hold, outputs
  named like the probe's, ``--gains``, a bad reference) is one line on
  stderr and status 2, before any simulation;
* ``erectctl report --controller FILE.py:OBJ`` writes a report that names
  the controller and has its margins (the very numbers of ``margins_table``),
  says that Lambda does not apply to it, and leaves a controller without a
  hold state out of the linear sections with the reason instead of failing.
"""

import json
import math

import numpy as np
import pytest

import erectctl
from erectctl.analysis import estimate_frequency_response
from erectctl.analysis.frest import default_frequencies
from erectctl.controllers.reference import load_controller
from erectctl.reports.document import format_number
from erectctl.reports.frequency import HTML_NAME, MARKDOWN_NAME
from erectctl.reports.frequency_estimates import agreement
from helpers import REPO, run_cli

EXAMPLE = REPO / "examples" / "pi_cross_coupling.py"
REF = f"{EXAMPLE}:PI_CC"
ANGLE = math.radians(30.0)
#: The validation band of issue 19 [rad/s], as in tests/test_frest.py.
BAND = default_frequencies()[default_frequencies() <= 100.0]

_NO_HOLD = """
import erectctl


@erectctl.njit
def drift_law(t, xc, ref, meas, cp, y, dxc):
    e = ref[0] - meas[0]
    y[0] = y[1] = cp[0] * e + xc[0]
    dxc[0] = e + cp[1]          # the state never rests: no hold


DRIFT = erectctl.Controller("drift", drift_law, parameters={"kp": 40.0, "bias": 1.0},
                            measurements=("theta",), states=("z",))
"""

_PROBE_NAMES = """
import erectctl


@erectctl.njit
def p_law(t, xc, ref, meas, cp, y, dxc):
    y[0] = y[1] = cp[0] * (ref[0] - meas[0])
    y[2] = ref[0] - meas[0]


CLASH = erectctl.Controller("clash", p_law, parameters={"kp": 300.0}, measurements=("theta",),
                            outputs=("u1", "u2", "frest_r"))
"""


@pytest.fixture(scope="module")
def ctrl():
    return load_controller(REF)


@pytest.fixture(scope="module")
def user_estimate(ctrl):
    """The example at the 30 deg hold, common loop, 1 mV (the rods far inside eps_v)."""
    return estimate_frequency_response(ctrl, angle=ANGLE, loop="common", amplitude=1e-3,
                                       frequencies=BAND)


def test_frest_of_the_example_agrees_with_its_linear_model(user_estimate):
    """Within 1 dB and 5 deg on every line of 1..100 rad/s, every line coherent."""
    est = user_estimate
    assert est.controller == "PI-CC"
    a = agreement(est)
    assert a.treatment == "at_rest" and est.linear_model.startswith("at rest")
    assert a.band_lines == BAND.size == a.coherent_lines
    assert a.agrees, a.reasons
    assert a.max_gain_error_db < 1.0 and a.max_phase_error_deg < 5.0
    # why it may: the rods stay far inside the seal friction's smoothing width
    assert est.rod_speed_peak < 0.1 * est.smoothing_widths["eps_v"]
    # the phase crosses -180 deg near 29 rad/s, inside the lines: one gain margin
    assert abs(est.margins["gain_margin_db"] - est.linear_margins["gain_margin_db"]) < 0.5
    assert abs(est.margins["phase_crossover"] - est.linear_margins["phase_crossover"]) < 1.0


def test_frest_command_line_takes_the_example(capsys):
    """The differential (synchronisation) loop through ``--controller FILE.py:OBJ --json``."""
    status, out, err = run_cli(["frest", "--controller", REF, "--angle", "30", "--loop",
                                "differential", "--json"], capsys)
    assert status == 0, err
    rep = json.loads(out)
    assert rep["controller"] == "PI-CC" and rep["loop"] == "differential"
    assert rep["linear_model"].startswith("at rest")
    w = np.array(rep["frequencies"])
    band = (w >= 1.0) & (w <= 100.0)
    coh = np.array(rep["coherence"])[band]
    dg = (np.array(rep["gain_db"]) - np.array(rep["linear_gain_db"]))[band]
    dp = (np.array(rep["phase_deg"]) - np.array(rep["linear_phase_deg"]))[band]
    dp = (dp + 180.0) % 360.0 - 180.0
    assert np.all(coh > 0.9)
    assert np.max(np.abs(dg)) < 1.0 and np.max(np.abs(dp)) < 5.0
    # both margins, read the same way on the same lines, agree
    m, lin = rep["margins"], rep["linear_margins_on_lines"]
    assert abs(m["phase_margin_deg"] - lin["phase_margin_deg"]) < 1.0
    assert abs(m["gain_margin_db"] - lin["gain_margin_db"]) < 0.5
    assert rep["linear_margins"]["phase_margin_deg"] > 0.0


def _one_line_status_2(status, out, err):
    lines = err.strip().splitlines()
    assert status == 2, (out, err)
    assert len(lines) == 1 and lines[0].startswith("erectctl: error: "), err
    assert out == ""
    return lines[0]


def test_frest_refuses_a_controller_without_a_hold_state(tmp_path, capsys):
    path = tmp_path / "drift.py"
    path.write_text(_NO_HOLD)
    line = _one_line_status_2(*run_cli(["frest", "--controller", f"{path}:DRIFT", "--angle",
                                        "30", "--json"], capsys))
    assert "controller 'drift' has no state at which it holds theta0 = 30.000 deg" in line
    assert "hold_state=" in line and "frequency response estimate needs" in line
    with pytest.raises(erectctl.errors.HoldStateError, match="hold_state="):
        estimate_frequency_response(load_controller(f"{path}:DRIFT"), angle=ANGLE)


@pytest.mark.parametrize("case", ["probe_names", "gains", "missing_name"])
def test_frest_bad_user_controllers_are_one_line_and_status_2(case, tmp_path, capsys):
    (tmp_path / "clash.py").write_text(_PROBE_NAMES)
    argv = ["frest", "--angle", "30", "--controller"]
    if case == "probe_names":
        argv += [f"{tmp_path / 'clash.py'}:CLASH"]
        words = ["'clash'", "frest_r", "rename them"]
    elif case == "gains":
        gains = tmp_path / "g.toml"
        assert run_cli(["gains", "--write", str(gains)], capsys)[0] == 0
        argv += [REF, "--gains", str(gains)]
        words = ["--gains is for the paper's controllers", "'PI-CC'"]
    else:
        argv += [f"{tmp_path / 'clash.py'}:NOPE"]
        words = ["--controller:", "has no name 'NOPE'", "its Controllers: CLASH"]
    line = _one_line_status_2(*run_cli(argv, capsys))
    for word in words:
        assert word in line, (word, line)


def test_margins_table_and_linearize_say_how_to_give_a_hold_state(tmp_path, capsys):
    path = tmp_path / "drift.py"
    path.write_text(_NO_HOLD)
    status, _out, err = run_cli(["linearize", "--angle", "30", "--controller",
                                 f"{path}:DRIFT"], capsys)
    assert status == 2                      # a usage error, as erectctl frest's
    assert err.startswith(f"erectctl: error: --controller {path}:DRIFT: controller 'drift' ")
    assert err.count("\n") == 1
    assert "no state at which it holds" in err and "hold_state=" in err
    from erectctl.analysis import margins_table
    with pytest.raises(erectctl.OperatingPointError) as exc:
        margins_table([30.0], load_controller(f"{path}:DRIFT"))
    assert isinstance(exc.value, erectctl.errors.HoldStateError)
    text = str(exc.value)
    assert "controller 'drift'" in text and "30.000 deg" in text
    assert "hold_state=f" in text and "f(op, evaluate, meas0, weights=None)" in text


def _section(md, start, end):
    return md.split(start)[1].split(end)[0]


def test_report_of_the_example_names_it_and_has_its_margins(ctrl, tmp_path, capsys):
    """The smallest report that takes the example through the margins: one hold, no runs,
    no estimates."""
    out = tmp_path / "rep"
    status, stdout, err = run_cli(["report", "--out", str(out), "--angles", "30",
                                   "--controller", REF, "--no-time-domain", "--no-estimates"],
                                  capsys)
    assert status == 0, err
    # report and figures together, nothing staged left behind
    assert sorted(p.name for p in out.iterdir()) == sorted([HTML_NAME, MARKDOWN_NAME,
                                                            "frequency"])
    figures = {p.name for p in (out / "frequency").iterdir()}
    assert {"bode_pi_cc.png", "margins_pi_cc.png", "sampled_margins.png"} <= figures
    md = (out / MARKDOWN_NAME).read_text(encoding="utf-8")
    assert "controllers PI-CC." in md
    assert "Your controller **PI-CC**" in md and "pi_cross_coupling.py" in md
    assert "kP = 40, kI = 80, kC = 1.5, tau = 2.6" in md
    # Section 3: the very margins of margins_table, in motion and at rest
    sec3 = _section(md, "## 3. Stability margins", "## 3b.")
    assert "### PI-CC" in sec3
    from erectctl.analysis import margins_table
    for model in ("in_motion", "at_rest"):
        row = next(r for r in margins_table([30.0], ctrl, as_frame=False, treatment=model)
                   if r["loop"] == "common")
        cells = (f"| 30 | {model} | common | {format_number(row['gain_margin_db'], 3)} | "
                 f"{format_number(row['phase_margin_deg'], 3)} |")
        assert cells in sec3, cells
    assert "### PI-CC: continuous" in _section(md, "## 3b.", "## 3c.")
    assert "| PI-CC | 30 |" in _section(md, "## 3c.", "## 4.")
    assert "Not for PI-CC: Lambda is the stability condition" in _section(md, "## 4.",
                                                                          "## 5.")
    html = (out / HTML_NAME).read_text(encoding="utf-8")
    assert "Your controller <strong>PI-CC</strong>" in html


def test_report_leaves_a_controller_without_a_hold_state_out_with_the_reason(tmp_path,
                                                                             capsys):
    path = tmp_path / "drift.py"
    path.write_text(_NO_HOLD)
    out = tmp_path / "rep"
    status, _stdout, err = run_cli(["report", "--out", str(out), "--angles", "30",
                                    "--controller", f"{path}:DRIFT", "--no-time-domain",
                                    "--no-estimates"], capsys)
    assert status == 0, err
    md = (out / MARKDOWN_NAME).read_text(encoding="utf-8")
    sec2 = _section(md, "## 2. Bode", "## 4.")
    assert "Not shown for drift: controller 'drift' has no state at which it holds" in sec2
    assert "hold_state=f" in sec2
    assert "Sections 2b, 3, 3b and 3c" in sec2 and "are left out" in sec2
    assert "| drift |" not in sec2 and "### drift" not in sec2
    assert "![bode_plant]" in sec2                  # the plant's own diagram stays


def test_report_beside_a_paper_controller_leaves_only_the_user_one_out(ctrl, tmp_path):
    """A controller without a hold state beside the example: the example is analysed, the
    other is named as left out in each linear section (API, one hold, no runs)."""
    from erectctl.reports.frequency import build_frequency_report
    path = tmp_path / "drift.py"
    path.write_text(_NO_HOLD)
    drift = load_controller(f"{path}:DRIFT")
    rep = build_frequency_report(tmp_path / "rep", angles=(30.0,), controllers=(ctrl, drift),
                                 include_time_domain=False, include_estimates=False)
    md = rep.markdown.read_text(encoding="utf-8")
    assert "Not shown for drift: controller 'drift' has no state" in _section(
        md, "## 2. Bode", "## 3.")
    for start, end in (("## 3. Stability", "## 3b."), ("## 3b.", "## 3c."),
                       ("## 3c.", "## 4.")):
        sec = _section(md, start, end)
        assert "Not shown for drift: its loop has no linear model" in sec
        assert "| drift |" not in sec and "### drift" not in sec
        assert "PI-CC" in sec


def test_report_refuses_clashing_names_before_any_work(tmp_path, capsys):
    out = tmp_path / "rep"
    line = _one_line_status_2(*run_cli(["report", "--out", str(out), "--controller", REF,
                                        "--controller", REF], capsys))
    assert "named twice" in line
    (tmp_path / "mine.py").write_text(_PROBE_NAMES.replace('"clash"', '"RISE-TAS"'))
    line = _one_line_status_2(*run_cli(["report", "--out", str(out), "--controller",
                                        f"{tmp_path / 'mine.py'}:CLASH"], capsys))
    assert "name of a paper controller" in line
    assert not out.exists()
