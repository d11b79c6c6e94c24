"""Tests of the command line (erectctl.cli, python -m erectctl)."""

import json
import math
import os
import pathlib
import re
import signal
import subprocess
import sys

import matplotlib.image
import pytest

from erectctl import cli
from helpers import repo_env
from helpers import run_cli as run

COMMAND_NAMES = [cmd.name for cmd in cli.COMMANDS]
EVENT_LINE = re.compile(r"^(stage change|in position)\s+cylinder (\d): "
                        r"t = \s*([-\d.]+) s, theta = \s*([-\d.]+) deg$")




def events(stdout):
    """{(event, cylinder): (time [s], angle [deg])} from the summary lines."""
    found = {}
    for line in stdout.splitlines():
        m = EVENT_LINE.match(line)
        if m:
            found[m.group(1), int(m.group(2))] = (float(m.group(3)), float(m.group(4)))
    return found


def test_top_level_help_lists_every_command(capsys):
    status, out, _ = run(["--help"], capsys)
    assert status == 0
    assert out.startswith("usage: erectctl")
    for name in COMMAND_NAMES:
        assert name in out


@pytest.mark.parametrize("name", COMMAND_NAMES)
def test_help_of_each_command(name, capsys):
    status, out, _ = run([name, "--help"], capsys)
    assert status == 0
    assert out.startswith(f"usage: erectctl {name}")


@pytest.mark.parametrize("argv", [
    ["plant", "--open-loop", "--bogus"],
    ["plant", "--open-loop", "--t-final", "-1"],
    ["plant", "--open-loop", "--u1", "fast"],
    ["plant", "--open-loop", "--u2", "nan"],
    ["plant"],
    ["no-such-command"],
    [],
])
def test_bad_arguments_exit_2_with_one_line_error(argv, capsys):
    status, out, err = run(argv, capsys)
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("erectctl") and "error:" in lines[0]


@pytest.mark.parametrize("text, field", [
    ("[cylinder]\nA1Z = -1.0\n", "cylinder.A1Z"),
    ("[load]\nmass = 1.0\n", "load.mass"),
    ("[load]\nm = \"heavy\"\n", "load.m"),
    ("[load\n", "malformed TOML"),
])
def test_bad_params_file_exits_2_naming_the_field(tmp_path, text, field, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    status, out, err = run(["plant", "--open-loop", "--params", str(path),
                            "--out", str(tmp_path)], capsys)
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("erectctl: error: ")
    assert field in lines[0]
    assert not (tmp_path / "plant_open_loop.png").exists()


def test_missing_params_file_exits_2(tmp_path, capsys):
    status, _, err = run(["plant", "--open-loop", "--params", str(tmp_path / "none.toml")],
                         capsys)
    assert status == 2
    assert "cannot read parameter file" in err


def test_open_loop_reports_stage_change_and_writes_png(tmp_path, capsys):
    out_dir = tmp_path / "reports"
    status, out, err = run(["plant", "--open-loop", "--t-final", "25",
                            "--out", str(out_dir)], capsys)
    assert status == 0, err
    found = events(out)
    for k in (1, 2):
        t_stage, angle = found["stage change", k]
        assert 40.0 < angle < 60.0
        assert 0.0 < t_stage < 25.0
    assert "max pressure" in out
    png = out_dir / "plant_open_loop.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    height, width = matplotlib.image.imread(png).shape[:2]
    assert height > 1000 and width > 1000


def test_open_loop_params_file_is_used(tmp_path, capsys, default_params):
    """A params file that only changes the load is accepted, and the run
    without disturbance and with the pumps off stays at rest."""
    path = tmp_path / "p.toml"
    default_params.replace(load={"m": 9000.0}).to_toml(path)
    status, out, err = run(["plant", "--open-loop", "--u1", "0", "--u2", "0",
                            "--no-disturbance", "--t-final", "1", "--params", str(path),
                            "--out", str(tmp_path)], capsys)
    assert status == 0, err
    assert "stage change  cylinder 1: not reached within 1 s" in out
    assert "in position   cylinder 2: not reached within 1 s" in out
    assert (tmp_path / "plant_open_loop.png").exists()


def test_python_dash_m_runs_the_cli():
    proc = subprocess.run([sys.executable, "-m", "erectctl", "--help"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    assert proc.stdout.startswith("usage: erectctl")


def test_console_script_when_installed():
    script = pathlib.Path(sys.executable).with_name("erectctl")
    if not script.exists():
        pytest.skip("erectctl is not installed in this environment")
    proc = subprocess.run([str(script), "plant", "--bogus"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1


def test_event_line_format_is_parsed():
    line = cli.plant._format_event("stage change", 1, 18.5, math.radians(50.7), 40.0)
    assert events(line)["stage change", 1] == (18.5, 50.7)


# -- parsing is light -------------------------------------------------------------------

_PARSE_ONLY = """
import json, sys
from erectctl import cli
for argv in (["--help"], ["simulate", "--help"], ["simulate", "--bogus"],
             ["plant", "--open-loop", "--t-final", "1e7"], ["report", "--angles", "0"]):
    try:
        cli.main(argv)
    except SystemExit:
        pass
heavy = ("numpy", "numba", "scipy", "control", "matplotlib", "llvmlite")
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in heavy)))
"""


def test_help_and_argument_errors_import_no_numerics():
    proc = subprocess.run([sys.executable, "-c", _PARSE_ONLY], env=repo_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []


def test_the_parser_copies_match_the_package():
    import erectctl
    from erectctl.analysis import PAPER_LAMBDA_GAINS
    from erectctl.cli import common, simulate as cli_simulate
    from erectctl.reports import FIGURE_NAMES
    from erectctl.reports.frequency import DEFAULT_ANGLES
    from erectctl.simulation import ENGINES, T_FINAL_MAX
    from erectctl.simulation.limits import U_LIMIT
    assert common.CONTROLLER_CHOICES == erectctl.CONTROLLER_NAMES
    from erectctl.analysis.network import CENTRES_CHOICES
    assert common.CENTRES_CHOICES == CENTRES_CHOICES
    assert common.ENGINE_CHOICES == ENGINES
    assert common.T_FINAL_MAX == T_FINAL_MAX and common.U_LIMIT == U_LIMIT
    assert common.DEFAULT_ANGLES == DEFAULT_ANGLES
    assert common.PAPER_LAMBDA_GAINS == PAPER_LAMBDA_GAINS
    assert cli_simulate._FIGURES == FIGURE_NAMES


# -- bounded arguments, hostile files ---------------------------------------------------

def _one_error_line(status, out, err, code=2):
    assert status == code, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("erectctl") and "error" in lines[0]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("argv", [
    ["plant", "--open-loop", "--t-final", "1e7"],
    ["plant", "--open-loop", "--t-final", "601"],
    ["plant", "--open-loop", "--u1", "1e308"],
    ["simulate", "--t-final", "1e9"],
    ["simulate", "--t-final", "0"],
    ["compare", "--t-final", "1e9"],
    ["report", "--t-final", "700"],
])
def test_durations_and_commands_are_bounded(argv, capsys):
    line = _one_error_line(*run(argv, capsys))
    assert "must lie in" in line


@pytest.mark.parametrize("content, why", [
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "not UTF-8 text"),
    (b"\xff\xfe[\x00l\x00o\x00a\x00d\x00]\x00", "not UTF-8 text"),
    (b"[load]\nm = 1.0\x00\n", "malformed TOML"),
    (("a = " + "[" * 5000 + "]" * 5000).encode(), "nested too deeply"),
    (b"# " + b"x" * (1 << 20) + b"\n", "larger than"),
    (b"[load]\nm = 1" + b"0" * 400 + b"\n", "load.m"),
    ("[load]\n\"m\u202e\" = 1.0\n".encode(), "unknown parameter"),
])
@pytest.mark.parametrize("command", [["plant", "--open-loop"], ["simulate", "--json"]])
def test_hostile_parameter_files_exit_2(tmp_path, capsys, content, why, command):
    path = tmp_path / "p.toml"
    path.write_bytes(content)
    out_dir = tmp_path / "out"
    line = _one_error_line(*run(command + ["--params", str(path), "--out", str(out_dir)],
                                capsys))
    assert why in line and str(path) in line
    assert "\u202e" not in line                     # shown escaped, not obeyed
    assert not out_dir.exists()


def test_the_output_location_is_checked_before_any_computation(tmp_path, capsys,
                                                                monkeypatch):
    import erectctl.reports
    import erectctl.simulation

    def no_run(*args, **kwargs):
        raise AssertionError("computed before checking --out")

    monkeypatch.setattr(erectctl.reports, "run_case", no_run)
    monkeypatch.setattr(erectctl.simulation, "simulate_open_loop", no_run)
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    for argv in (["simulate", "--json", "--out", str(blocker)],
                 ["simulate", "--out", str(blocker / "sub")],
                 ["plant", "--open-loop", "--out", str(blocker)],
                 ["compare", "--out", str(blocker)],
                 ["report", "--out", str(blocker)]):
        line = _one_error_line(*run(argv, capsys))
        assert "--out" in line and "not a directory" in line
    figures = tmp_path / "figs"
    (figures / "case1_sync_errors.png").mkdir(parents=True)
    (figures / "case1_tracking.png").write_bytes(b"old")
    line = _one_error_line(*run(["simulate", "--out", str(figures)], capsys))
    assert "case1_sync_errors.png is a directory" in line
    assert (figures / "case1_tracking.png").read_bytes() == b"old"
    (tmp_path / "rep" / "frequency_domain.md").mkdir(parents=True)
    line = _one_error_line(*run(["report", "--out", str(tmp_path / "rep")], capsys))
    assert "frequency_domain.md is a directory" in line


# -- diagnostics and exit status --------------------------------------------------------

def test_a_load_that_does_not_lift_exits_3_with_the_reason(tmp_path, capsys, default_params):
    path = tmp_path / "heavy.toml"
    default_params.replace(load={"m": 60000.0, "J": 2e6}).to_toml(path)
    status, out, err = run(["simulate", "--controller", "RISE-TAS", "--params", str(path),
                            "--t-final", "5", "--json"], capsys)
    assert status == cli.common.EXIT_NOT_ERECTED == 3
    data = json.loads(out)
    assert data["ok"] is False and data["results"][0]["ok"] is False
    fatal = [w for w in data["results"][0]["warnings"] if w["fatal"]]
    assert [w["kind"] for w in fatal] == ["not_lifted"]
    assert "erectctl: error: case 1, RISE-TAS: the load did not lift" in err
    assert "erectctl: warning: case 1, RISE-TAS: relief valve" in err
    assert "Traceback" not in err


# -- interrupts, pipes, atomic outputs --------------------------------------------------

def _png_complete(path):
    data = path.read_bytes()
    return data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82")


def _figure_set(directory):
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


def _no_temporaries(directory):
    return [p.name for p in directory.rglob("*") if p.name.startswith(".")] == []


@pytest.fixture
def old_figures(tmp_path, capsys):
    out_dir = tmp_path / "figs"
    status, _out, err = run(["simulate", "--controller", "RISE-NN-TAS", "--t-final", "1",
                             "--out", str(out_dir)], capsys)
    assert status == 0, err
    return out_dir, _figure_set(out_dir)


def test_ctrl_c_while_figures_are_written_leaves_the_old_set(old_figures, capsys,
                                                             monkeypatch):
    from erectctl.reports import comparison_figures
    out_dir, old = old_figures
    real = comparison_figures.plot_errors

    def interrupted(runs, kind):
        if kind == "sync":                      # the third figure, after two are staged
            raise KeyboardInterrupt
        return real(runs, kind)

    monkeypatch.setattr(comparison_figures, "plot_errors", interrupted)
    status, out, err = run(["simulate", "--controller", "RISE-NN-TAS", "--t-final", "1.5",
                            "--out", str(out_dir)], capsys)
    assert status == 130 and out == ""
    assert err.splitlines()[-1] == "erectctl: interrupted"
    assert _figure_set(out_dir) == old
    assert _no_temporaries(out_dir)
    monkeypatch.setattr(comparison_figures, "plot_errors", real)
    status, _out, err = run(["simulate", "--controller", "RISE-NN-TAS", "--t-final", "1.5",
                             "--out", str(out_dir)], capsys)
    assert status == 0, err
    new = _figure_set(out_dir)
    assert set(new) == set(old) and all(new[k] != old[k] for k in old)
    assert all(_png_complete(out_dir / k) for k in new)


def test_an_interrupt_a_library_swallows_still_stops_the_command(tmp_path, capsys,
                                                                 monkeypatch):
    import signal

    import erectctl.reports
    real = erectctl.reports.run_case

    def swallowing(*args, **kwargs):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            pass                                # what a careless library might do
        return real(*args, **kwargs)

    monkeypatch.setattr(erectctl.reports, "run_case", swallowing)
    out_dir = tmp_path / "figs"
    status, out, err = run(["simulate", "--controller", "RISE-TAS", "--t-final", "0.2",
                            "--out", str(out_dir)], capsys)
    assert status == 130 and out == "" and err.splitlines()[-1] == "erectctl: interrupted"
    assert not out_dir.exists()


def _cli_process(argv, **kwargs):
    env = dict(repo_env(), ERECTCTL_BACKGROUND_COMPILE="0", **kwargs.pop("env", {}))
    return subprocess.Popen([sys.executable, "-m", "erectctl", *argv], env=env, text=True,
                            **kwargs)


def test_sigint_in_a_real_run_gives_130_and_the_old_or_the_new_set(old_figures):
    out_dir, old = old_figures
    proc = _cli_process(["simulate", "--controller", "RISE-NN-TAS", "--t-final", "1.5",
                         "--out", str(out_dir)], stdout=subprocess.PIPE,
                        stderr=subprocess.PIPE)
    lines = []
    for line in proc.stderr:                    # figures are drawn once the run finished
        lines.append(line)
        if "finished" in line:
            proc.send_signal(signal.SIGINT)
            break
    out, rest = proc.communicate(timeout=300)
    err = "".join(lines) + rest
    assert "Traceback" not in err
    new = _figure_set(out_dir)
    assert _no_temporaries(out_dir)
    assert all(_png_complete(out_dir / k) for k in new)
    if proc.returncode == 130:
        assert err.splitlines()[-1] == "erectctl: interrupted" and out == ""
        assert new == old
    else:                                       # the signal came after the last rename
        assert proc.returncode == 0, err
        assert set(new) == set(old) and all(new[k] != old[k] for k in old)


def test_sigint_during_a_compile_is_one_line(tmp_path):
    proc = _cli_process(["simulate", "--controller", "RISE-TAS", "--t-final", "0.5",
                         "--json"], env={"NUMBA_CACHE_DIR": str(tmp_path / "cold")},
                        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    for line in proc.stderr:
        if "started" in line:                   # compiling from an empty cache now
            proc.send_signal(signal.SIGINT)
            break
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert out == "" and err.strip().splitlines() == ["erectctl: interrupted"]


@pytest.mark.parametrize("argv", [["--help"], ["check-gains"]])
def test_a_closed_pipe_ends_quietly(argv):
    read_end, write_end = os.pipe()
    os.close(read_end)                          # the reader is gone before the first write
    try:
        proc = _cli_process(argv, stdout=write_end, stderr=subprocess.PIPE)
        _out, err = proc.communicate(timeout=300)
    finally:
        os.close(write_end)
    # argparse itself ignores a failed write of --help (status 0); a command's output
    # meets the closed pipe in main(), which ends with 141 (128 + SIGPIPE)
    expected = {0, 141} if argv == ["--help"] else {cli.common.EXIT_BROKEN_PIPE}
    assert proc.returncode in expected
    assert err == ""


# -- default outputs do not dirty the checkout ------------------------------------------

def test_default_outputs_are_not_tracked_and_ignored():
    from erectctl.cli.common import DEFAULT_OUTPUT_DIR
    from erectctl.cli.simulate import DEFAULT_FIGURE_DIR
    from helpers import REPO
    assert DEFAULT_FIGURE_DIR == DEFAULT_OUTPUT_DIR
    assert f"/{DEFAULT_OUTPUT_DIR}/" in (REPO / ".gitignore").read_text().split()
    assert not (REPO / DEFAULT_OUTPUT_DIR).is_relative_to(REPO / "reports")
    parser = cli.build_parser()
    plant = parser.parse_args(["plant", "--open-loop"])
    sim = parser.parse_args(["simulate"])
    assert plant.out == DEFAULT_OUTPUT_DIR and sim.out is None


def test_simulate_writes_its_figures_into_the_default_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, out, err = run(["simulate", "--controller", "RISE-TAS", "--t-final", "0.3"],
                           capsys)
    assert status == 0, err
    assert sorted(p.name for p in (tmp_path / "erectctl-output").iterdir()) == [
        "case1_inputs.png", "case1_sync_errors.png", "case1_tracking.png",
        "case1_tracking_errors.png"]
    assert "wrote erectctl-output/case1_tracking.png" in out


# -- issue 20: output locations the permission bits do not judge; compare's status -------

def _unwritable_locations(tmp_path):
    """Locations no run can write: below a regular file, and (Linux) below /proc, where
    even root's permission bits say "writable" but nothing can be created."""
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    places = [blocker / "sub"]
    if os.path.isdir("/proc/self"):
        places.append(pathlib.Path("/proc/erectctl-out"))
    return places


def _writing_commands(out, tmp_path):
    from helpers import REPO
    folder = tmp_path / "campaign-folder"
    folder.mkdir(exist_ok=True)
    spec = str(REPO / "campaigns" / "load_uncertainty.toml")
    return [["plant", "--open-loop", "--out", str(out)],
            ["simulate", "--out", str(out)],
            ["simulate", "--json", "--out", str(out)],
            ["compare", "--out", str(out)],
            ["report", "--out", str(out)],
            ["campaign", spec, "--out", str(out)],
            ["campaign-overview", str(folder), "--out", str(out / "overview.md")],
            ["tune-report", str(folder), "--out", str(out / "tuning.md")],
            ["gains", "--write", str(out / "gains.toml")]]


def test_every_writing_command_refuses_an_unwritable_location_before_computing(
        tmp_path, capsys, monkeypatch):
    import erectctl.campaign
    import erectctl.reports
    import erectctl.reports.frequency
    import erectctl.reports.overview
    import erectctl.reports.tuning
    import erectctl.simulation

    def no_run(*args, **kwargs):
        raise AssertionError("computed before checking the output location")

    monkeypatch.setattr(erectctl.reports, "run_case", no_run)
    monkeypatch.setattr(erectctl.simulation, "simulate_open_loop", no_run)
    monkeypatch.setattr(erectctl.reports.frequency, "build_frequency_report", no_run)
    monkeypatch.setattr(erectctl.campaign, "run", no_run)
    monkeypatch.setattr(erectctl.reports.overview, "write_overview", no_run)
    monkeypatch.setattr(erectctl.reports.tuning, "write_tuning_report", no_run)
    for out in _unwritable_locations(tmp_path):
        for argv in _writing_commands(out, tmp_path):
            line = _one_error_line(*run(argv, capsys))
            assert str(out) in line, (argv, line)
            assert not out.exists()


def test_the_output_probe_leaves_nothing_behind(tmp_path):
    from erectctl._io import check_output_dir
    (tmp_path / "figures").mkdir()
    check_output_dir(tmp_path, ["a.md", "figures/b.png", "new/c.png"])
    check_output_dir(tmp_path / "missing" / "deeper", ["a.md"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figures"]
    assert list((tmp_path / "figures").iterdir()) == []


def _case_runs(case, failed=()):
    from types import SimpleNamespace
    lost = SimpleNamespace(kind="tracking_lost", fatal=True,
                           message="the load lost the reference (|theta - x1d| > 5 deg)")
    relief = SimpleNamespace(kind="relief_open", fatal=False, message="relief valve open")
    results = {name: SimpleNamespace(ok=name not in failed,
                                     warnings=[relief] + ([lost] if name in failed else []))
               for name in cli.common.CONTROLLER_CHOICES}
    return SimpleNamespace(case=case, results=results)


def test_compare_status_separates_a_written_report_from_a_strict_check():
    from erectctl.cli.simulate import compare_status
    good = [_case_runs(1), _case_runs(2)]
    assert compare_status(good, "r/paper_comparison.md") == (0, None)
    assert compare_status(good, "r/paper_comparison.md", strict=True) == (0, None)
    mixed = [_case_runs(1), _case_runs(2, failed=("RISE-NN-TAS",))]
    status, line = compare_status(mixed, "r/paper_comparison.md")
    assert status == cli.common.EXIT_OK
    assert "1 of 8 runs not ok" in line and "case 2 RISE-NN-TAS (tracking_lost)" in line
    assert "r/paper_comparison.md" in line and "\n" not in line
    status, line = compare_status(mixed, "r/paper_comparison.md", strict=True)
    assert status == cli.common.EXIT_NOT_ERECTED and "exit status 3" in line


@pytest.mark.parametrize("extra, code", [([], 0), (["--strict"], 3)])
def test_compare_reports_progress_of_the_studies_and_its_status(tmp_path, capsys,
                                                                  monkeypatch, extra, code):
    import erectctl.reports

    def fake_run_case(case, progress=None, **kwargs):
        progress(f"case {case}: started")
        return _case_runs(case, failed=("RISE-NN-TAS",) if case == 2 else ())

    def fake_write(out, command, runs, progress=None, **kwargs):
        assert progress is not None, "the studies get no progress callback"
        progress("sampled study, case 1: PID-CC at 1000 Hz")
        return pathlib.Path(out) / "paper_comparison.md"

    monkeypatch.setattr(erectctl.reports, "run_case", fake_run_case)
    monkeypatch.setattr(erectctl.reports, "write_comparison", fake_write)
    status, out, err = run(["compare", "--out", str(tmp_path)] + extra, capsys)
    assert status == code, err
    assert "erectctl: sampled study, case 1: PID-CC at 1000 Hz" in err.splitlines()
    summary = [line for line in err.splitlines() if line.startswith("erectctl compare:")]
    assert len(summary) == 1 and "case 2 RISE-NN-TAS (tracking_lost)" in summary[0]
    assert out.strip() == f"wrote {tmp_path / 'paper_comparison.md'}"
