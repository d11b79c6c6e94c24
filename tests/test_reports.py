"""The comparison report (erectctl.reports) and its commands (erectctl simulate, compare).

Every run here is short (a few seconds of simulated time), so the checks are
about the interface and the definitions, plus one physics check of the
lumped uncertainty the network figure compares against.
"""

import json
import math

import matplotlib.image
import numpy as np
import pytest

import erectctl
from erectctl import Gains, reports
from erectctl.model.kinematics import lever_arm
from helpers import run_cli as run

PNG = b"\x89PNG\r\n\x1a\n"




@pytest.fixture(scope="module")
def short_runs():
    """The four controllers over the first 2 s of case 1 (no stage change yet)."""
    return reports.run_case(1, t_final=2.0)


# -- erectctl simulate -----------------------------------------------------------------

def test_simulate_json_prints_one_object_with_the_schema(capsys):
    status, out, err = run(["simulate", "--case", "2", "--controller", "RISE-NN-TAS",
                            "--json", "--t-final", "1"], capsys)
    assert status == 0, err
    data = json.loads(out)                           # exactly one object on stdout
    assert out.strip().count("\n") == 0
    assert data["case"] == 2
    assert [r["controller"] for r in data["results"]] == ["RISE-NN-TAS"]
    entry = data["results"][0]
    for kind, unit in (("tracking", "deg"), ("sync", "mm")):
        m = entry[kind]
        assert m["unit"] == unit
        assert set(m) >= {"Me", "mu", "sigma"}
        assert all(math.isfinite(m[k]) and m[k] >= 0.0 for k in ("Me", "mu", "sigma"))
        assert m["Me"] >= m["mu"]
    assert entry["wall_s"] > 0.0
    lines = err.strip().splitlines()
    assert len(lines) == 2 and "started" in lines[0] and "finished" in lines[1]


def test_simulate_prints_tables_and_writes_figures(tmp_path, capsys):
    status, out, err = run(["simulate", "--controller", "RISE-NN-TAS", "--t-final", "1",
                            "--out", str(tmp_path)], capsys)
    assert status == 0, err
    assert "[deg]" in out and "[mm]" in out and "RISE-NN-TAS" in out
    for name in reports.FIGURE_NAMES:
        png = tmp_path / f"case1_{name}.png"
        assert png.read_bytes()[:8] == PNG, name
        assert f"wrote {png}" in out


@pytest.mark.parametrize("argv", [
    ["simulate", "--case", "3"],
    ["simulate", "--controller", "LQR"],
    ["simulate", "--engine", "fast"],
    ["simulate", "--t-final", "-1"],
    ["simulate", "--bogus"],
    ["compare", "--t-final", "nan"],
])
def test_bad_arguments_exit_2_with_one_line(argv, capsys):
    status, out, err = run(argv, capsys)
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0]


@pytest.mark.parametrize("option", ["--params", "--nominal"])
@pytest.mark.parametrize("text, field", [
    ("[load]\nm = -1.0\n", "load.m"),
    ("[pump]\nspeed = 3.0\n", "pump.speed"),
    ("[load\n", "malformed TOML"),
])
def test_bad_parameter_file_exits_2_before_any_run(tmp_path, capsys, option, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    status, out, err = run(["simulate", option, str(path), "--json"], capsys)
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("erectctl: error: ") and field in lines[0]


def test_missing_parameter_file_exits_2(tmp_path, capsys):
    status, _out, err = run(["simulate", "--params", str(tmp_path / "none.toml")], capsys)
    assert status == 2
    assert "cannot read parameter file" in err


# -- erectctl.reports --------------------------------------------------------------------

def test_tables_and_json_carry_units(short_runs):
    text = reports.format_tables(short_runs)
    for name in erectctl.CONTROLLER_NAMES:
        assert text.count(name) == 2
    assert "M_e [deg]" in text and "M_e [mm]" in text
    data = reports.summary_json(short_runs)
    assert json.loads(json.dumps(data)) == data
    assert [r["controller"] for r in data["results"]] == list(erectctl.CONTROLLER_NAMES)


def test_report_on_a_short_run(short_runs, tmp_path):
    """Before the stage change no event is reached: the checks say so instead of failing."""
    paths = reports.write_figures(short_runs, tmp_path / "figures")
    assert set(paths) == set(reports.FIGURE_NAMES)
    for path in paths.values():
        height, width = matplotlib.image.imread(path).shape[:2]
        assert height > 500 and width > 800
    claims = reports.check_claims(short_runs)
    statements = [c.statement for c in claims]
    assert sum("ranks" in s for s in statements) == 3
    transient = [c for c in claims if "transient" in c.statement]
    assert len(transient) == 2 and not any(c.passed for c in transient)
    figures = {1: {k: p.relative_to(tmp_path) for k, p in paths.items()}}
    text = reports.build_report([short_runs], figures)
    assert "## Discussion" in text and "## Checks of the paper's claims" in text
    assert "**PASS**" in text or "**FAIL**" in text
    assert "(figures/case1_tracking.png)" in text
    assert "degrees" in text and "millimetres" in text
    for name, (me, mu, sigma) in reports.PAPER_TABLES[(1, "tracking")].items():
        assert f"| {name} |" in text and f"{me:.4f}" in text


def test_transient_ratio_definition(short_runs):
    """The ratio is the windowed peak over the median outside, by hand."""
    res = short_runs.results["RISE-TAS"]
    tr = reports.transient_ratios(res, short_runs.params)
    assert all(not math.isfinite(x.time) for x in tr.values())      # no event in 2 s
    err = np.abs(np.degrees(res.signals["tracking_error"]))
    assert tr["stage change"].baseline == pytest.approx(np.median(err))


def test_lumped_uncertainty_of_an_exact_model_is_the_disturbance():
    """With a plant equal to the nominal model (no stated errors, no seal friction)
    the only thing the nominal model lacks mid-stroke is d(t), so Delta_d is the
    disturbance moment as a thrust: -d(t) / tau(theta)."""
    exact = erectctl.nominal_parameters(errors={})
    res = erectctl.simulate("RISE-TAS", 1, params=exact, nominal=exact, t_final=3.0)
    lump = reports.lumped_uncertainty(res, exact, exact)
    tau = np.array([lever_arm(th, exact.mechanism.geometry)[0]
                    for th in res.signals["theta"]])
    dist = exact.disturbance
    d_thrust = dist.amplitude * np.sin(dist.omega * res.t) / tau
    after = res.t >= 1.0                        # after lift-off from the retracted stops
    residual = np.max(np.abs(lump[after] + d_thrust[after]))
    assert residual < 0.02 * np.max(np.abs(d_thrust))         # measured: 0.6 %
    with pytest.raises(ValueError):
        reports.lumped_uncertainty(erectctl.simulate("PID-CC", 1, t_final=0.2))


def test_nn_correlation_of_a_signal_with_itself(short_runs):
    res = short_runs.results["RISE-NN-TAS"]
    assert reports.nn_correlation(res, res.signals["nn_thrust"], skip=0.5) == \
        pytest.approx(1.0)
    assert reports.nn_correlation(res, -res.signals["nn_thrust"], skip=0.5) == \
        pytest.approx(-1.0)


def test_report_studies_on_a_short_run(short_runs):
    """The energy audit and the collision study on 2 s runs: every run passive and
    balanced, every mode and lambda run, and both sections in the report."""
    from erectctl.reports import studies
    audit = studies.energy_audit([short_runs], ideal=False)
    assert set(audit.balances) == {(1, name) for name in erectctl.CONTROLLER_NAMES}
    assert all(b.passive and b.residual < 0.01 for b in audit.balances.values())
    coll = studies.collision_study([short_runs], controllers=("RISE-TAS",), lambdas=(0.1,))
    modes = {(r.mode, r.lam) for r in coll.rows}
    assert {m for m, _lam in modes} == {"off", "paper", "events", "full"}
    assert ("events", 0.1) in modes and ("events", coll.default_lambda) in modes
    assert coll.default_mode == erectctl.Gains().collision.value
    assert all(math.isnan(r.stage_change) for r in coll.rows)     # no stage change in 2 s
    text = reports.build_report([short_runs], {}, studies={"energy": audit, "collision": coll})
    assert "## Energy audit" in text and "## Collision compensation" in text
    assert "4 of 4 runs are passive" in text


def test_sensor_sets_take_one_element_of_the_realistic_sensors():
    from erectctl.reports.studies import SENSOR_SETS, sensor_set
    real = erectctl.realistic_sensors(3)
    ideal = erectctl.Sensors(seed=3)
    assert sensor_set("realistic", 3) == real and sensor_set("ideal", 3) == ideal
    differs = {label: {f for f in erectctl.MEASUREMENT_NAMES
                       if getattr(sensor_set(label, 3), f) != getattr(ideal, f)}
               for label in SENSOR_SETS}
    assert differs["encoder"] == {"theta"} and sensor_set("encoder").rate_sensor
    assert differs["rate estimate"] == {"theta_dot"}
    assert sensor_set("rate estimate").rate_filter == real.rate_filter
    assert differs["encoder + rate estimate"] == {"theta", "theta_dot"}
    assert differs["pressures"] == {"P_Z1", "P_F1", "P_Z2", "P_F2"}
    assert differs["extensions"] == {"xp1", "xp2"}
    assert differs["realistic"] == set(erectctl.MEASUREMENT_NAMES)
    with pytest.raises(ValueError, match="unknown sensor set"):
        sensor_set("gyro")


def test_sampled_study_on_a_short_run(short_runs):
    """Every controller at 1 kHz with the realistic sensors, the decomposition of the
    three thrust-allocating controllers, and a section whose numbers are the rows'."""
    from erectctl.reports import studies
    study = studies.sampled_study([short_runs], sample_times=(1e-3,))
    assert len(study.rows) == 4 + 3 * (len(studies.SENSOR_SETS) - 1)
    assert all(r.delay == pytest.approx(0.5e-3) for r in study.rows)
    for name in erectctl.CONTROLLER_NAMES:
        cont = study.row(1, name, 0)
        assert cont.tracking_Me == short_runs.results[name].tracking.Me
        if name in studies.DECOMPOSITION_CONTROLLERS:      # exact sensors at 1 kHz: no loss
            assert study.row(1, name, 1e-3, "ideal").ok
    text = reports.build_report([short_runs], {}, studies={"sampled": study})
    section = text.split("## Sampled-data control with realistic sensors")[1].split("\n## ")[0]
    from erectctl.reports.format import sig4 as _fmt
    r = study.row(1, "RISE-TAS", 1e-3)
    assert f"| RISE-TAS | {_fmt(short_runs.results['RISE-TAS'].tracking.Me)} | " \
        f"{_fmt(r.tracking_Me)} |" in section
    assert "### What breaks first" in section
    for name in studies.DECOMPOSITION_CONTROLLERS:
        ideal = study.row(1, name, 1e-3, "ideal")
        singles = [lab for lab in studies.SENSOR_SETS[1:-1] if lab != "encoder + rate estimate"]
        worst = max(singles, key=lambda lab: (not study.row(1, name, 1e-3, lab).ok,
                                              study.row(1, name, 1e-3, lab).tracking_Me
                                              / ideal.tracking_Me))
        line = next(ln for ln in section.splitlines() if ln.startswith(f"- **{name}**"))
        assert f"the {worst}" in line


def test_antiwindup_study_on_a_short_run(short_runs):
    """Off rows are the comparison runs; the freeze rows are runs with the option; the
    section's table and sentences carry the rows' numbers."""
    from erectctl.reports import studies
    from erectctl.reports.format import sig4 as _fmt
    study = studies.antiwindup_study([short_runs])
    assert [(r.controller, r.anti_windup) for r in study.rows] == [
        (n, m) for n in studies.ANTIWINDUP_CONTROLLERS for m in ("off", "freeze")]
    assert study.u_max == short_runs.nominal.pump.u_max
    assert study.width == Gains().anti_windup_width
    for name in studies.ANTIWINDUP_CONTROLLERS:
        off, on = study.row(1, name, "off"), study.row(1, name, "freeze")
        assert off.tracking_Me == short_runs.results[name].tracking.Me
        assert off.sync_Me == short_runs.results[name].sync.Me
        ref = erectctl.simulate(name, 1, gains=Gains(anti_windup="freeze"),
                                t_final=short_runs.results[name].t[-1])
        assert on.tracking_Me == ref.tracking.Me and on.ok == ref.ok
    text = reports.build_report([short_runs], {}, studies={"antiwindup": study})
    section = text.split("## Anti-windup (ours, not the paper's)")[1].split("\n## ")[0]
    assert "not the paper's" in text and "every table above is without it" in section
    r = study.row(1, "RISE-TAS", "freeze")
    assert (f"| 1 | RISE-TAS | freeze | {_fmt(r.tracking_Me)} | {_fmt(r.sync_Me)} | "
            f"{_fmt(r.saturation_s)} |") in section
    line = next(ln for ln in section.splitlines() if ln.startswith("- **RISE-TAS**, case 1"))
    assert "ok either way" in line and f"-> {_fmt(r.tracking_Me)} deg" in line
    # the tables above the section are those of the report without the study
    plain = reports.build_report([short_runs], {})
    assert plain.split("## Checks")[0] in text


def test_simulate_with_designed_centres(capsys):
    status, out, _err = run(["simulate", "--case", "1", "--controller", "RISE-NN-TAS",
                             "--centres", "designed", "--json", "--t-final", "1"], capsys)
    assert status == 0
    assert json.loads(out)["results"][0]["controller"] == "RISE-NN-TAS"
    status, _out, err = run(["simulate", "--centres", "kmeans"], capsys)
    assert status == 2 and "--centres" in err


def test_network_choice_lives_with_the_network_design():
    """The paper's centres come with the gains unchanged; an unknown choice is refused
    with the value and the choices (the CLI's --centres reads this function)."""
    from erectctl.analysis.network import CENTRES_CHOICES, network_choice
    from erectctl.controllers.nn import paper_network
    gains = Gains(k1=3.0)
    net, same = network_choice("paper", gains=gains)
    assert same is gains
    assert np.array_equal(net.centres, paper_network().centres)
    with pytest.raises(erectctl.ParameterError, match=r"'hexagonal'.*\['paper', 'designed'\]"):
        network_choice("hexagonal")
    assert CENTRES_CHOICES == ("paper", "designed")
    from erectctl.cli import common
    assert common.CENTRES_CHOICES == CENTRES_CHOICES


def test_report_formats_read_the_same_in_every_report():
    """The shared formats: a sample rate, a percentage, a missing statistic, a non-finite
    table entry -- one function each, used by the comparison, frequency and campaign reports."""
    from erectctl.reports import format as fmt
    assert (fmt.hz(1e-3), fmt.hz(2e-3), fmt.hz(1e-4)) == ("1 kHz", "500 Hz", "10 kHz")
    assert (fmt.ms(2.5e-3), fmt.ms(math.inf)) == ("2.5", "inf")
    assert (fmt.percent(0.1234), fmt.percent(None)) == ("12.3 %", "-")
    assert (fmt.sig4(math.nan), fmt.sig4(1234.567)) == ("n/a", "1235")
    assert (fmt.format_number(math.nan), fmt.format_number(-math.inf)) == ("-", "-inf")
    assert fmt.format_optional(None) == "-" and fmt.format_optional(0.123456) == "0.123"
    from erectctl.reports.document import format_number
    assert format_number is fmt.format_number
