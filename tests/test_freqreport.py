"""Tests of erectctl.reports.frequency and ``erectctl report``: one reduced report is built.

The HTML must be self-contained (every image a PNG data URI), the Markdown
twin's image links must resolve, and headless Chromium must render the HTML
with every image decoded (skipped, with the reason, where no Chromium is
installed).
"""

import base64
import math
import re
import shutil
import subprocess

import pytest

import erectctl
from erectctl import cli
from erectctl.errors import OutputError, ParameterError
from erectctl.reports.frequency import (FIGURE_DIR, HTML_NAME, MARKDOWN_NAME,
                                        build_frequency_report, linear_step_validation)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
ANGLES = (15.0, 60.0)                      # [deg], one hold on each side of the stage change
CONTROLLERS = ("RISE-TAS",)
_IMG_SRC = re.compile(r"<img\b[^>]*?\bsrc=\"([^\"]*)\"", re.IGNORECASE)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("freqreport")
    return build_frequency_report(out, angles=ANGLES, controllers=CONTROLLERS,
                                  include_time_domain=True, t_final=1.5)


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no headless Chromium on this machine: none of chromium, chromium-browser, "
                "google-chrome is on PATH (apt-get install -y chromium)")


def test_html_is_self_contained(report):
    text = report.html.read_text(encoding="utf-8")
    srcs = _IMG_SRC.findall(text)
    assert len(srcs) == len(report.figures) >= 8
    for src in srcs:
        assert src.startswith("data:image/png;base64,"), src[:60]
        assert base64.b64decode(src.split(",", 1)[1], validate=True).startswith(PNG_SIGNATURE)
    # No other external resource: no links, scripts or stylesheets by URL.
    assert not re.search(r"<(link|script)\b", text, re.IGNORECASE)
    assert not re.search(r"\b(href|src)=\"(?!data:)", text, re.IGNORECASE)


def test_html_has_every_section(report):
    text = report.html.read_text(encoding="utf-8")
    for heading in ("1. Holds", "2. Bode diagrams", "3. Stability margins",
                    "3b. Sampled-data control", "3c. Limit cycles", "4. The gain condition",
                    "5. Linear model against the nonlinear plant",
                    "6. Time-domain comparison"):
        assert heading in text
    assert "Lambda is positive definite" in text
    assert text.count("<table>") >= 14


def test_sampled_section_has_continuous_and_sampled_margins(report):
    md = report.markdown.read_text(encoding="utf-8")
    section = md.split("## 3b.")[1].split("## 4.")[0]
    assert "PM [deg] cont / 1 kHz / 500 Hz" in section
    assert "realistic_sensors()" in section and "no rate sensor" in section
    # every hold and loop of the reduced report, continuous / 1 kHz / 500 Hz
    rows = [ln for ln in section.splitlines()
            if ln.startswith("| 15 |") or ln.startswith("| 60 |")]
    assert len(rows) == 8 and all(ln.count(" / ") == 8 for ln in rows)
    # the verdict names the first loop to lose stability, in whichever of its three forms
    assert ("breaks first" in section or "No loop loses stability" in section
            or "unstable already at T =" in section)
    if "| <= 1 (" in section:
        assert "unstable already at T = 1 ms" in section


def test_limit_cycle_section_predicts_and_says_what_it_could_not_measure(report):
    md = report.markdown.read_text(encoding="utf-8")
    section = md.split("## 3c.")[1].split("## 4.")[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| RISE-TAS | 15 |")
            or ln.startswith("| RISE-TAS | 60 |")]
    assert len(rows) == 2 and all(ln.count("v = ") == 2 for ln in rows)
    # the 1.5 s runs never reach the window (2 s to 1 s before the stage change)
    assert "no run reaches the measuring window" in section
    assert "Gains: the paper's (no gain file)." in md


def test_measured_loops_section_gives_the_verdict_from_the_numbers(report):
    """Section 2b: RISE-TAS's estimates at the hold agree; the verdict names what is missing."""
    md = report.markdown.read_text(encoding="utf-8")
    section = md.split("## 2b.")[1].split("## 3.")[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| RISE-TAS |")]
    assert len(rows) == 4                         # 2 loops x (hold, in motion)
    assert sum("| at the hold | " in ln and "| at_rest |" in ln for ln in rows) == 2
    assert sum("| in motion" in ln and "| in_motion |" in ln for ln in rows) == 2
    assert section.count("RISE-TAS, common loop, at the 30 deg hold, 10 mV: **agrees**") == 1
    assert "Not in this report, so not validated here: PID-CC." in section
    assert "frest_rise_tas.png" in section
    # the multiloop disk margins beside the loop-at-a-time ones
    assert "alpha, u1 and u2 together [-]" in md.split("## 3.")[1]


def test_markdown_twin_links_resolve(report):
    md = report.markdown
    assert md.name == MARKDOWN_NAME and report.html.name == HTML_NAME
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md.read_text(encoding="utf-8"))
    assert len(links) == len(report.figures)
    for link in links:
        assert link.startswith(f"{FIGURE_DIR}/")
        path = md.parent / link
        assert path.is_file(), link
        assert path.read_bytes().startswith(PNG_SIGNATURE)


def test_linear_step_validation_is_within_two_percent():
    chk = linear_step_validation(15.0)
    assert set(chk.mismatch) == {"theta", "P_Z1", "F1"}
    assert all(0.0 <= m < 0.02 for m in chk.mismatch.values()), chk.mismatch
    assert chk.max_stage_rate < 0.05e-3          # well below the smoothing widths [m/s]


@pytest.mark.parametrize("kwargs, match", [
    (dict(angles=()), "at least one"),
    (dict(angles=(95.0,)), "between 0 and 90"),
    (dict(controllers=("LQR",)), "unknown controller"),
    (dict(t_final=-1.0), r"t_final = -1 s is outside \(0, 600\] s"),
    (dict(t_final=1e9), r"t_final = 1e\+09 s is outside"),
])
def test_bad_arguments_raise(tmp_path, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        build_frequency_report(tmp_path, **kwargs)


def test_a_directory_in_place_of_the_markdown_fails_before_any_work(tmp_path):
    """The HTML/Markdown pair is one set: nothing is computed or replaced."""
    (tmp_path / MARKDOWN_NAME).mkdir()
    (tmp_path / HTML_NAME).write_text("old")
    with pytest.raises(OutputError, match=f"{MARKDOWN_NAME} is a directory"):
        build_frequency_report(tmp_path, angles=ANGLES, controllers=CONTROLLERS,
                               include_time_domain=False)
    assert (tmp_path / HTML_NAME).read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [HTML_NAME, MARKDOWN_NAME]


def test_cli_rejects_bad_arguments(capsys):
    for argv in (["report", "--angles", "0"], ["report", "--controllers", "X"],
                 ["report", "--angles", "a,b"]):
        with pytest.raises(SystemExit) as exc:
            cli.main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("erectctl report: error:") and "\n" not in err


@pytest.mark.parametrize("flag, measured", [([], True), (["--no-estimates"], False)])
def test_cli_passes_whether_to_measure_the_loops(flag, measured, tmp_path, monkeypatch,
                                                  capsys):
    import erectctl.reports.frequency as freq
    seen = {}

    def fake(out, **kwargs):
        seen.update(kwargs)
        return freq.FrequencyReport(html=tmp_path / HTML_NAME, markdown=tmp_path / MARKDOWN_NAME,
                                    figures=(), wall_s=0.0)

    monkeypatch.setattr(freq, "build_frequency_report", fake)
    assert cli.main(["report", "--out", str(tmp_path), "--no-time-domain"] + flag) == 0
    assert seen["include_estimates"] is measured and seen["include_time_domain"] is False
    capsys.readouterr()


def test_cli_help_lists_report(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0
    assert "report" in capsys.readouterr().out


_CHECK_SCRIPT = """<script>
window.addEventListener("load", function () {
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) {
    if (imgs[i].complete && imgs[i].naturalWidth > 0) { ok++; }
  }
  var d = document.createElement("div");
  d.id = "imgcheck";
  d.textContent = ok + "/" + imgs.length;
  document.body.appendChild(d);
});
</script>"""


def _run_chromium(exe, *args):
    try:
        return subprocess.run([exe, "--headless", "--disable-gpu", "--no-sandbox",
                               "--disable-dev-shm-usage", *args], capture_output=True,
                              text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail("headless Chromium did not finish within 120 s")


def test_chromium_renders_every_figure(report, tmp_path):
    exe = _chromium()
    page = tmp_path / "checked.html"
    text = report.html.read_text(encoding="utf-8")
    page.write_text(text.replace("</body>", _CHECK_SCRIPT + "\n</body>"), encoding="utf-8")
    dom = _run_chromium(exe, "--virtual-time-budget=5000", "--dump-dom", page.as_uri())
    match = re.search(r'<div id="imgcheck">(\d+)/(\d+)</div>', dom.stdout)
    assert match, f"no image check in the DOM (rc {dom.returncode}): {dom.stderr[-500:]}"
    loaded, total = int(match.group(1)), int(match.group(2))
    assert total == len(report.figures) > 0
    assert loaded == total
    shot = tmp_path / "shot.png"
    _run_chromium(exe, f"--screenshot={shot}", "--window-size=1200,2400",
                  "--virtual-time-budget=5000", report.html.as_uri())
    assert shot.is_file()
    data = shot.read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 20_000


def test_limit_cycle_section_without_runs_gives_the_predictions(tmp_path):
    from erectctl.reports.cycles import section_limit_cycles
    from erectctl.reports.document import Document, Figure
    doc = Document()
    assert section_limit_cycles(doc, (30.0,), ("RFC-TAS",), params=erectctl.Parameters()) == []
    text = " ".join(getattr(b, "text", "") for b in doc.blocks)
    assert "simulated side was not run" in text
    table = next(b for b in doc.blocks if hasattr(b, "rows"))
    # the predictions at rest, in motion in each case and with the pumps saturated; on
    # the limited charge supply none of them is a cycle (tests/test_describing.py,
    # LIMITED_CYCLE), and the table says so
    assert table.rows[0][:2] == ["RFC-TAS", "30"] and len(table.rows[0]) == 6
    assert table.rows[0][3].startswith("v = ") and all(table.rows[0][2:])
    assert [b.name for b in doc.blocks if isinstance(b, Figure)] == ["describing_rfc_tas"]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured, case 2: with the limited charge supply the run still shows RFC-TAS's "
    "1.47 Hz cycle but the describing function finds no stable cycle (its "
    "linear part is taken at a hold, where the charge supply is not saturated): the "
    "verdict has no prediction to quote (tests/test_describing.py, LIMITED_CYCLE)"))
def test_limit_cycle_verdict_for_rfc_tas_is_computed():
    """Section 3c on the full runs: the verdict quotes the prediction against the run."""
    import math

    import numpy as np

    from erectctl.analysis import describing as D
    from erectctl.reports import event_times, run_case
    from erectctl.reports.cycles import measure_run, section_limit_cycles
    from erectctl.reports.document import Document, format_number
    params = erectctl.Parameters()
    runs = {c: run_case(c, ("RFC-TAS",), params=params) for c in (1, 2)}
    doc = Document()
    pairs = section_limit_cycles(doc, (30.0,), ("RFC-TAS",), params=params, runs=runs)
    verdict = next(b.text for b in doc.blocks if getattr(b, "text", "").startswith("**Verdict"))
    res = runs[2].results["RFC-TAS"]
    ev = event_times(res, params)
    window = (res.t > 2.0) & (res.t < ev.stage_change - 1.0)
    _f, a_sim = D.oscillation(res.t, np.degrees(res.signals["tracking_error"]), window)
    m = measure_run(res, params, 2, "RFC-TAS")
    assert m.amplitude_deg == a_sim
    cyc = [c for c in D.limit_cycles(math.radians(m.angle_deg), "RFC-TAS", params,
                                     speed=m.speed) if c.stable]
    assert len(cyc) == 1 and [c for c in pairs[1][1] if c.stable] == cyc
    ratio = cyc[0].angle_amplitude_deg / a_sim
    assert f"amplitude ratio {format_number(ratio, 3)}" in verdict
    assert f"frequency ratio {cyc[0].frequency_hz / m.rate_frequency_hz:.4f}" in verdict
    if not 0.5 <= ratio <= 2.0:
        assert "misses by a factor" in verdict and "Why:" in verdict
    assert "RFC-TAS, case 1: no stable cycle predicted" in verdict


def test_cli_report_with_a_gain_file(tmp_path, capsys):
    """One gain changed: the header says so, and Lambda and the margins follow it."""
    import math

    from erectctl.analysis import lyapunov_matrix, margins
    from erectctl.controllers.gainfile import GainSet
    from erectctl.reports.document import format_number
    path = tmp_path / "k3.toml"
    path.write_text("[rise]\nk3 = 45.0\n", encoding="utf-8")
    out = tmp_path / "rep"
    assert cli.main(["report", "--out", str(out), "--angles", "30", "--controllers",
                     "RISE-TAS", "--no-time-domain", "--gains", str(path)]) == 0
    md = (out / MARKDOWN_NAME).read_text(encoding="utf-8")
    assert f"Gains: the gain file `{path}`" in md and "rise.k3 = 45 (paper: 30)" in md
    lam = md.split("## 4.")[1].split("## 5.")[0]
    ours = lyapunov_matrix(k1=10.0, k2=10.0, k3=45.0, k4=30.0, kr=20.0).kappa_min
    paper = lyapunov_matrix(k1=10.0, k2=10.0, k3=30.0, k4=30.0, kr=20.0).kappa_min
    assert f"kappa_min = {ours:.4g} 1/s" in lam and f"{ours:.4g}" != f"{paper:.4g}"
    g = GainSet.from_toml(path)
    pm = margins(math.radians(30.0), "RISE-TAS", gains=g.rise)["loops"]["common"]
    m0 = margins(math.radians(30.0), "RISE-TAS")
    pm0, pm0_model = m0["loops"]["common"], m0["treatment"]      # the default, in motion
    assert pm0_model == "in_motion"
    cell = format_number(pm["phase_margin_deg"], 3)
    assert cell != format_number(pm0["phase_margin_deg"], 3)
    sec3 = md.split("## 3. Stability margins")[1].split("## 3b.")[0]
    assert (f"| 30 | {pm0_model} | common | {format_number(pm['gain_margin_db'], 3)} | {cell} |"
            in sec3)
    capsys.readouterr()


@pytest.mark.parametrize("text", ["[rise]\nk9 = 1\n", "[rise]\nk3 = -4\n", "\x00\x01"])
def test_cli_report_refuses_a_bad_gain_file_before_any_work(tmp_path, capsys, text):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "rep"
    from helpers import run_cli
    status, stdout, err = run_cli(["report", "--out", str(out), "--angles", "30",
                                   "--controllers", "RISE-TAS", "--no-time-domain",
                                   "--gains", str(path)], capsys)
    assert status == 2 and stdout == ""
    err = err.strip()
    assert err.startswith("erectctl: error:") and "\n" not in err and "bad.toml" in err
    assert "holds" not in err                       # refused before the first section
    assert not out.exists() or not any(out.iterdir())


def test_report_refuses_gains_that_are_not_a_gain_set(tmp_path):
    with pytest.raises(ParameterError, match="GainSet"):
        build_frequency_report(tmp_path, gains={"k1": 1.0})


def _margins_row(deg, loop, pm, stable=True, T=None, wc=10.0):
    row = {"angle_deg": deg, "loop": loop, "phase_margin_deg": pm, "closed_loop_stable": stable,
           "gain_crossover": wc, "disk_margin": 0.5, "gain_margin_db": 10.0}
    return row if T is None else dict(row, sample_time=T)


def _sampled_margins(limit_a, limit_b, stable_b=True):
    """A Section 3b study of two controllers, A and B, at one hold and 1 kHz, by hand."""
    from erectctl.reports.sampled_margins import SampledMargins

    def limit(T, at_min=True):
        return [{"sample_time": T, "stable_at_t_min": at_min, "angle_deg": 30.0,
                 "mode_frequency": 50.0}]

    return SampledMargins(
        controllers=("A", "B"), angles=(30.0,), times=(1e-3,), delay_fraction=0.5,
        sensors=erectctl.realistic_sensors(),
        continuous={"A": [_margins_row(30.0, "common", 60.0)],
                    "B": [_margins_row(30.0, "common", 50.0, wc=20.0)]},
        sampled={"A": [_margins_row(30.0, "common", 55.0, T=1e-3)],
                 "B": [_margins_row(30.0, "common", 40.0, stable=stable_b, T=1e-3)]},
        limits={"A": limit(limit_a), "A ideal": limit(math.inf),
                "B": limit(limit_b), "B ideal": limit(0.04)},
        noise={"A": [], "B": []}, tradeoff_angle=30.0, steps=(), step_pm={}, filters=())


def test_sampled_verdict_is_computed_from_the_study_numbers():
    """The prose of Section 3b follows its numbers: the phase-margin drop of each stable
    sampled loop, the controller that loses stability at the shortest T, unstable loops."""
    from erectctl.reports.sampled_margins import sampled_verdict, summary_row
    text = sampled_verdict(_sampled_margins(0.02, 0.01))
    assert "drops by A 5 deg, B 10 deg" in text
    assert "B breaks first" in text and "unstable from T = 10 ms" in text
    assert "continuous common-mode crossover there is 20 rad/s" in text
    assert "against 40 ms with a rate sensor and no delay" in text
    assert "Every sampled loop at 1 kHz is stable at every hold." in text
    quiet = sampled_verdict(_sampled_margins(math.inf, math.inf, stable_b=False))
    assert "No loop loses stability for T up to 100 ms." in quiet
    assert "drops by A 5 deg over" in quiet                   # B's sampled loop is unstable
    assert "Unstable sampled loops: B at 1 kHz." in quiet
    assert summary_row(_sampled_margins(math.inf, 0.01), "B")[-3:] == [
        "10 (30 deg, mode 50 rad/s)", "40 (30 deg, mode 50 rad/s)", "- (unstable)"]
