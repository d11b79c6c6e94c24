"""Tests of erectctl.reports.frequency and ``erectctl report``: one reduced report is built.

The HTML must be self-contained (every image a PNG data URI), the Markdown
twin's image links must resolve, and headless Chromium must render the HTML
with every image decoded (skipped, with the reason, where no Chromium is
installed).
"""

import base64
import re
import shutil
import subprocess

import pytest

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
                    "3b. Sampled-data control", "4. The gain condition",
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
