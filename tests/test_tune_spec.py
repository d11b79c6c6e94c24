"""The tuning spec (erectctl.tune.load_tune_spec) and the pieces of one design's evaluation.

Every bad key of the spec is refused before any run, the message naming the
key, the value and the bound; the campaign tables go through the campaign's
own parser (its messages); the pump metrics are the time averages they claim
on a run whose commands are known; the margins constraint is met or missed
as the bound moves across the loop's own margin.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from erectctl import Parameters, ParameterError
from erectctl.controllers.gainfile import GainSet
from erectctl.tune import load_tune_spec
from erectctl.tune.evaluate import (constraint_values, design_gains, margin_value,
                                    pump_metrics, statistic)

BASE = {
    "tune": {"controller": "RISE-TAS", "trials": 10, "seed": 1},
    "design": {"k2": {"low": 5.0, "high": 40.0, "log": True}},
    "campaign": {"cases": [1], "samples": 4, "seed": 4, "sample_time": 1e-3},
    "uncertain": {"load.m": {"distribution": "uniform", "low": -0.15, "high": 0.15,
                             "relative": True}},
    "objectives": {"tracking_Me": "p95"},
    "constraints": {"lambda_positive": True},
}


def _with(path, value):
    """BASE with the key ``path`` (a tuple) set to ``value`` (None: removed)."""
    import copy
    data = copy.deepcopy(BASE)
    node = data
    for key in path[:-1]:
        node = node.setdefault(key, {})
    if value is None:
        node.pop(path[-1], None)
    else:
        node[path[-1]] = value
    return data


def test_the_minimal_spec_of_the_issue_loads():
    spec = load_tune_spec(BASE)
    assert spec.controller == "RISE-TAS" and spec.sampler == "tpe"
    assert spec.campaign.controllers == ("RISE-TAS",) and spec.campaign.samples == 4
    assert spec.validation_seed == 5 and spec.validation_factor == 5
    assert spec.constraints.names() == ("lambda_positive", "run_ok")
    two = load_tune_spec(_with(("objectives", "sync_Me"), "max"))
    assert two.sampler == "nsga2" and two.directions == ["minimize", "minimize"]


@pytest.mark.parametrize("path, value, words", [
    (("tune", "controller"), "LQR", ["tune.controller", "'LQR'", "RISE-TAS"]),
    (("tune", "trials"), 0, ["tune.trials", "0", "[1, 100000]"]),
    (("tune", "seed"), -1, ["tune.seed", "-1"]),
    (("tune", "sampler"), "random", ["tune.sampler", "'random'", "'cmaes'"]),
    (("tune", "colour"), 1, ["tune.colour", "unknown key"]),
    (("tune", "validation_seed"), 4, ["tune.validation_seed", "campaign.seed"]),
    (("tune", "search_rtol"), 0.1, ["tune.search_rtol", "0.1", "[1e-12, 0.01]"]),
    (("tune", "search_rtol"), 0.0, ["tune.search_rtol", "0.0", "[1e-12, 0.01]"]),
    (("tune", "search_rtol"), "loose", ["tune.search_rtol", "expected a number", "'loose'"]),
    (("design", "k2", "low"), 50.0, ["design.\"k2\".high", "40.0", "> low = 50.0"]),
    (("design", "k2", "low"), -1.0, ["design.\"k2\".low", "-1.0", "> 0 with log = true"]),
    (("design", "kP"), {"low": 1.0, "high": 2.0}, ["design.\"kP\"", "not a gain of RISE-TAS"]),
    (("design", "k2", "high"), "big", ["design.\"k2\".high", "expected a number", "'big'"]),
    (("design", "k2", "step"), 1.0, ["design.\"k2\".step", "unknown key"]),
    (("design", "collision"), {"low": 0.0, "high": 1.0},
     ["design.\"collision\".choices", "required", "is an option", "'events'"]),
    (("design", "collision"), {"choices": ["paper", "some"]},
     ["design.\"collision\".choices[1]", "'some'", "'full'"]),
    (("design", "collision"), {"choices": "full"},
     ["design.\"collision\".choices", "'full'", "non-empty list"]),
    (("design", "collision"), {"choices": ["full", "full"]},
     ["design.\"collision\".choices[1]", "given twice"]),
    (("design", "anti_windup"), {"choices": ["off"], "log": True},
     ["design.\"anti_windup\".log", "choices or a range, not both"]),
    (("design", "stage_lambda"), {"low": 0.1, "high": 0.9},
     ["design.\"stage_lambda\"", "not a gain of RISE-TAS"]),
    (("design", "k1"), {"choices": [1.0, "two"]},
     ["design.\"k1\".choices[1]", "expected a number", "'two'"]),
    (("design", "k1"), {"choices": [1.0, -2.0]}, ["design.\"k1\".choices[1]", "-2.0", "gains.k1"]),
    (("design", "k2", "also"), ["k2"], ["design.\"k2\".also[0]", "a design variable of its own"]),
    (("design", "k2", "also"), ["k4", "k4"], ["design.\"k2\".also[1]", "tied to 'k2' already"]),
    (("design", "k2", "also"), ["kP"], ["design.\"k2\".also[0]", "'kP' is not a gain"]),
    (("design", "k2", "also"), ["collision"], ["design.\"k2\".also[0]", "not options"]),
    (("design", "k2", "also"), "k4", ["design.\"k2\".also", "a list of gain names"]),
    (("objectives", "tracking_Me"), "p99", ["objectives.tracking_Me", "'p99'", "'p95'"]),
    (("objectives", "overshoot"), "max", ["objectives.overshoot", "unknown key"]),
    (("constraints", "pump_saturation"), 1.5, ["constraints.pump_saturation", "1.5", "< 1"]),
    (("constraints", "passes"), 0.0, ["constraints.passes", "0.0", "(0, 1]"]),
    (("constraints", "peak_pressure"), -3.0, ["constraints.peak_pressure", "-3.0", "(0, inf]"]),
    (("constraints", "passes"), 1.2, ["constraints.passes", "1.2", "(0, 1]"]),
    (("constraints", "passes"), True, ["constraints.passes", "expected a number"]),
    (("constraints", "margins"), {"angles_deg": [95.0], "gain_margin_db": 6.0},
     ["constraints.margins.angles_deg", "95.0", "(0, 90)"]),
    (("constraints", "margins"), {"angles_deg": [30.0]},
     ["constraints.margins", "gain_margin_db, phase_margin_deg"]),
    (("constraints", "margins"), {"angles_deg": [30.0], "phase_margin_deg": -5.0},
     ["constraints.margins.phase_margin_deg", "-5.0", "outside [0, inf]"]),
    (("campaign", "controllers"), ["PID-CC"], ["campaign.controllers", "tune.controller"]),
    (("campaign", "samples"), 0, ["campaign.samples", "0"]),
    (("variants",), {"a": {}}, ["variants", "leave [variants] out"]),
])
def test_a_bad_key_is_refused_naming_key_value_and_bound(path, value, words):
    with pytest.raises(ParameterError) as exc:
        load_tune_spec(_with(path, value))
    message = str(exc.value)
    for word in words:
        assert word in message, (word, message)


def test_a_design_bound_outside_the_gain_range_is_refused():
    data = _with(("design", "k2"), {"low": 0.0, "high": 5.0})
    with pytest.raises(ParameterError, match=r'design\."k2"\.low: 0\.0: .*gains\.k2'):
        load_tune_spec(data)


def test_constraints_that_do_not_apply_to_the_controller_are_refused():
    data = _with(("tune", "controller"), "PID-CC")
    data["design"] = {"kP": {"low": 10.0, "high": 80.0}}
    with pytest.raises(ParameterError, match="lambda_positive.*not of PID-CC"):
        load_tune_spec(data)
    data["constraints"] = {"relief_open": False}
    spec = load_tune_spec(data)
    gains = design_gains(spec, {"kP": 55.0})
    assert gains.pid.kP == 55.0 and gains.rise == GainSet().rise


def test_cmaes_takes_one_objective_only():
    data = _with(("objectives", "sync_Me"), "p95")
    data["tune"]["sampler"] = "cmaes"
    with pytest.raises(ParameterError, match="tune.sampler.*'cmaes' optimises one objective"):
        load_tune_spec(data)


def test_the_fingerprint_ignores_the_number_of_trials_only():
    a = load_tune_spec(BASE)
    assert load_tune_spec(_with(("tune", "trials"), 50)).fingerprint() == a.fingerprint()
    assert load_tune_spec(_with(("tune", "seed"), 2)).fingerprint() != a.fingerprint()
    assert load_tune_spec(_with(("campaign", "samples"), 5)).fingerprint() != a.fingerprint()
    # trials at another tolerance are another study
    assert load_tune_spec(_with(("tune", "search_rtol"), 1e-3)).fingerprint() != a.fingerprint()


def test_pump_metrics_are_the_time_averages_of_the_commands():
    """u1 = 4 V, u2 = 0 V for half the run, then both at 2 u_max: RMS, saturation share."""
    params = Parameters()
    u_max = params.pump.u_max
    t = np.linspace(0.0, 2.0, 2001)
    late = t >= 1.0
    u1 = np.where(late, 2 * u_max, 4.0)
    u2 = np.where(late, 2 * u_max, 0.0)
    result = SimpleNamespace(t=t, signals={"u1": u1, "u2": u2}, states=None)
    m = pump_metrics(result, params)
    expected = math.sqrt(np.trapezoid(0.5 * (u1 ** 2 + u2 ** 2), t) / 2.0)
    assert m["pump_rms"] == pytest.approx(expected)
    assert math.sqrt((8.0 + 4 * u_max ** 2) / 2.0) == pytest.approx(m["pump_rms"], rel=1e-3)
    assert m["pump_saturation_share"] == pytest.approx(0.5, abs=1e-3)
    assert math.isnan(m["pump_energy"])                  # no states: no power audit


def test_statistics_of_failed_runs():
    assert statistic([1.0, math.nan, 3.0], "max") == 3.0
    assert statistic([math.nan], "p95") == math.inf
    assert statistic([1.0, 2.0, 3.0], "mean") == 2.0


def test_the_run_constraints_count_the_runs_that_miss_them():
    spec = load_tune_spec(_with(("constraints",), {"relief_open": False, "run_ok": True,
                                                   "pump_saturation": 0.1}))
    rows = [{"relief_open": True, "error": "", "ok": True, "pump_saturation_share": 0.3},
            {"relief_open": False, "error": "boom", "ok": False,
             "pump_saturation_share": math.nan},
            {"relief_open": False, "error": "", "ok": True, "pump_saturation_share": 0.05}]
    cons = constraint_values(spec, rows, GainSet())
    assert cons == pytest.approx({"pump_saturation": 0.2, "relief_open": 1 / 3,
                                  "run_ok": 1 / 3})


def test_peak_pressure_is_the_largest_peak_of_the_runs_less_its_bound():
    spec = load_tune_spec(_with(("constraints",), {"peak_pressure": 20.0, "run_ok": False}))
    assert spec.constraints.names() == ("peak_pressure",)
    rows = [{"peak_pressure_MPa": p} for p in (12.5, 21.75, math.nan, 18.0)]
    assert constraint_values(spec, rows, GainSet()) == {"peak_pressure": 1.75}
    rows = [{"peak_pressure_MPa": p} for p in (12.5, 19.0)]
    assert constraint_values(spec, rows, GainSet()) == {"peak_pressure": -1.0}


def test_passes_is_its_bound_less_the_share_of_runs_that_pass():
    spec = load_tune_spec(_with(("constraints",), {"passes": 0.95}))
    assert spec.constraints.names() == ("run_ok", "passes")
    rows = [{"error": "", "ok": True, "passed": p} for p in (True, True, False, True)]
    assert constraint_values(spec, rows, GainSet())["passes"] == pytest.approx(0.95 - 0.75)
    rows = [dict(r, passed=True) for r in rows]
    assert constraint_values(spec, rows, GainSet())["passes"] == pytest.approx(-0.05)


def test_also_ties_gains_to_a_design_variable():
    spec = load_tune_spec(_with(("design", "k2", "also"), ["k3", "k4"]))
    assert spec.design[0].also == ("k3", "k4")
    assert spec.design[0].describe() == "`k2` (= `k3`) (= `k4`) in [5, 40] (log)"
    g = design_gains(spec, {"k2": 7.5}).rise
    assert (g.k2, g.k3, g.k4, g.k1) == (7.5, 7.5, 7.5, GainSet().rise.k1)
    # the bounds hold for the tied gains too, and only tied specs change the fingerprint
    with pytest.raises(ParameterError, match=r'design\."beta"\.low: .*gains\.eps_sign'):
        load_tune_spec(_with(("design", "beta"), {"low": 0.0, "high": 5.0,
                                                  "also": ["eps_sign"]}))
    assert load_tune_spec(BASE).fingerprint() == load_tune_spec(
        _with(("design", "k2", "also"), [])).fingerprint()


def test_an_option_takes_its_choices_and_reaches_the_gains():
    spec = load_tune_spec(_with(("design", "collision"), {"choices": ["paper", "full"]}))
    var = spec.design[-1]
    assert var.categorical and var.choices == ("paper", "full") and var.low is None
    assert var.describe() == "`collision` in {paper, full}"
    gains = design_gains(spec, {"k2": 12.0, "collision": "full"})
    assert gains.rise.collision.value == "full" and gains.rise.k2 == 12.0
    numbers = load_tune_spec(_with(("design", "k2"), {"choices": [5, 10.0]}))
    assert numbers.design[0].choices == (5.0, 10.0)
    assert design_gains(numbers, {"k2": 10.0}).rise.k2 == 10.0


def test_the_margin_constraint_is_met_or_missed_around_the_loops_own_margin():
    """Continuous loop of RISE-TAS at 70 deg: the differential loop's phase margin decides."""
    data = _with(("campaign", "sample_time"), None)
    data["constraints"] = {"margins": {"angles_deg": [70.0], "phase_margin_deg": 1.0,
                                       "loops": ["differential"]}}
    spec = load_tune_spec(data)
    value, rows = margin_value(spec, GainSet())
    pm = rows[0]["phase_margin_deg"]
    assert rows[0]["stable"] and 1.0 < pm < 179.0
    assert value == pytest.approx(1.0 - pm)
    data["constraints"]["margins"]["phase_margin_deg"] = pm + 5.0
    value, _rows = margin_value(load_tune_spec(data), GainSet())
    assert value == pytest.approx(5.0)


def test_the_committed_studies_are_those_of_part_5_with_equal_budgets():
    """tunes/*.toml: 1 kHz, delay T/2, erectctl.realistic_sensors(), m and J within
    +-15 %, beta_e log-normal with sigma 0.3; the same scenario set and budget for all."""
    from erectctl import realistic_sensors
    from erectctl.tune.evaluate import loop_sensors
    from helpers import REPO
    specs = {name: load_tune_spec(REPO / "tunes" / f"{name}.toml")
             for name in ("rise_tas", "rise_nn_tas", "pid_cc")}
    assert [s.controller for s in specs.values()] == ["RISE-TAS", "RISE-NN-TAS", "PID-CC"]
    for spec in specs.values():
        camp = spec.campaign
        assert camp.sample_time == 1e-3 and camp.delay == camp.sample_time / 2
        assert loop_sensors(camp) == realistic_sensors()
        dists = {u.name: u.distribution.as_dict() for u in camp.uncertain}
        assert set(dists) == {"load.m", "load.J", "fluid.beta_e"}
        for name in ("load.m", "load.J"):
            assert (dists[name]["kind"], dists[name]["low"], dists[name]["high"]) == (
                "uniform", -0.15, 0.15)
        assert dists["fluid.beta_e"]["kind"] == "lognormal"
        assert dists["fluid.beta_e"]["sigma"] == 0.3
        assert dists["fluid.beta_e"]["median"] == Parameters().fluid.beta_e
    # one budget for the three (the files say why it is not the issue's 200 x 20)
    budgets = {(s.trials, s.campaign.samples, s.sampler, s.startup_trials,
                s.validation_factor, s.search_rtol, s.constraints.peak_pressure,
                s.constraints.relief_open, s.constraints.passes) for s in specs.values()}
    assert budgets == {(80, 10, "tpe", 10, 5, 1e-3, 20.0, False, 0.95)}
    # the options that decide what happens at the stops are the RISE studies' to choose
    for name in ("rise_tas", "rise_nn_tas"):
        options = {d.name: d.choices for d in specs[name].design if d.categorical}
        assert options == {"collision": ("off", "paper", "events", "full"),
                           "anti_windup": ("off", "freeze")}
        assert [d.also for d in specs[name].design if d.name == "k3"] == [("k4",)]
    scenario_sets = {_scenario_set(s.campaign) for s in specs.values()}
    assert len(scenario_sets) == 1


def _scenario_set(campaign):
    """The scenario set of a campaign spec (everything but its controller and name)."""
    import json
    data = campaign.as_dict()
    for key in ("name", "controllers", "chunk"):
        data.pop(key)
    return json.dumps(data, sort_keys=True, default=repr)


def test_a_users_controller_is_named_by_file_relative_to_the_spec(tmp_path):
    """``controller = "FILE.py:NAME"`` in a spec file: the path is taken from the spec's
    folder, the controller's own parameters are the design variables, and a bad
    reference is one error naming the key and the file."""
    import shutil
    from helpers import REPO
    shutil.copy(REPO / "examples" / "pi_cross_coupling.py", tmp_path / "pi_cc.py")
    text = ('[tune]\ncontroller = "pi_cc.py:PI_CC"\ntrials = 4\nseed = 1\n'
            '[design."kP"]\nlow = 10.0\nhigh = 200.0\nlog = true\n'
            '[campaign]\ncases = [1]\nsamples = 2\nseed = 4\n'
            '[objectives]\ntracking_Me = "p95"\n')
    (tmp_path / "spec.toml").write_text(text, encoding="utf-8")
    spec = load_tune_spec(tmp_path / "spec.toml")
    assert spec.controller.name == "PI-CC"
    assert [d.name for d in spec.design] == ["kP"]
    (tmp_path / "bad.toml").write_text(text.replace("pi_cc.py:PI_CC", "nope.py:PI_CC"),
                                       encoding="utf-8")
    with pytest.raises(ParameterError, match=r"tune\.controller.*nope\.py") as err:
        load_tune_spec(tmp_path / "bad.toml")
    assert "\n" not in str(err.value)


def test_the_benchmark_spec_is_the_issue_s_minimal_spec():
    """benchmarks/specs/tune_minimal.toml, whose study is timed in benchmarks/README.md, is
    issue 21's minimal spec as the issue gives it: RISE-TAS, k2 in [5, 40] (log), 200
    trials x 20 samples of m +-15 %, 1 kHz, ideal sensors, no delay, the default rtol."""
    from erectctl import Sensors
    from erectctl.tune.evaluate import loop_sensors
    from helpers import REPO
    spec = load_tune_spec(REPO / "benchmarks" / "specs" / "tune_minimal.toml")
    assert (spec.controller, spec.trials, spec.seed, spec.search_rtol) == ("RISE-TAS", 200, 2,
                                                                           None)
    assert [(d.name, d.low, d.high, d.log) for d in spec.design] == [("k2", 5.0, 40.0, True)]
    camp = spec.campaign
    assert (camp.cases, camp.samples, camp.seed, camp.sample_time) == ((1,), 20, 4, 1e-3)
    assert not camp.delay and loop_sensors(camp) == Sensors()
    assert [(u.name, u.distribution.as_dict()["low"], u.distribution.as_dict()["high"])
            for u in camp.uncertain] == [("load.m", -0.15, 0.15)]
    assert [o.label for o in spec.objectives] == ["p95 tracking_Me [deg]"]


def test_the_timed_search_spec_is_the_minimal_spec_with_a_search_rtol():
    """benchmarks/specs/tune_minimal_search.toml: the minimal spec and search_rtol 1e-3."""
    import dataclasses

    from helpers import REPO
    base = load_tune_spec(REPO / "benchmarks" / "specs" / "tune_minimal.toml")
    timed = load_tune_spec(REPO / "benchmarks" / "specs" / "tune_minimal_search.toml")
    assert timed.search_rtol == 1e-3
    same = dataclasses.replace(timed, search_rtol=None, source=base.source,
                               campaign=dataclasses.replace(timed.campaign,
                                                            name=base.campaign.name))
    assert same == base                  # named after its file, otherwise the same spec
