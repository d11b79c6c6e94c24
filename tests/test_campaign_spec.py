"""Campaign specs (erectctl.campaign.spec): a good spec parses, every bad one is refused
with ParameterError naming the key and the reason, and ``erectctl campaign`` exits 2
with one line."""

import copy
import math

import pytest

from erectctl import ParameterError, Parameters, cli
from erectctl.campaign import load_spec
from erectctl.campaign.spec import DEFAULT_SCENARIO, DEFAULT_VARIANT, MAX_CHUNK, default_chunk

GOOD = {
    "campaign": {"controllers": ["RISE-NN-TAS", "PID-CC"], "cases": [1], "samples": 200,
                 "seed": 7},
    "uncertain": {"load.m": {"distribution": "uniform", "low": -0.15, "high": 0.15,
                             "relative": True}},
    "thresholds": {"tracking_Me_deg": 0.5, "sync_Me_mm": 2.0},
}

#: The issue's example, verbatim but for the sensor fault (its engine is not in yet).
ISSUE_EXAMPLE = """
[campaign]
controllers = ["RISE-NN-TAS", "PID-CC"]
cases = [1]
samples = 200
seed = 7

[uncertain."load.m"]
distribution = "uniform"    # uniform | normal | truncnormal | lognormal
low = -0.15                 # relative = true: fractions of the nominal value
high = 0.15
relative = true

[thresholds]
tracking_Me_deg = 0.5
sync_Me_mm = 2.0
"""


def _with(path, value):
    """GOOD with the dotted ``path`` set to ``value`` (None deletes it)."""
    data = copy.deepcopy(GOOD)
    keys = path.split("/")
    node = data
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    if value is None:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


def test_the_issue_example_parses():
    spec = load_spec(ISSUE_EXAMPLE)
    assert spec.controllers == ("RISE-NN-TAS", "PID-CC") and spec.cases == (1,)
    assert spec.samples == 200 and spec.seed == 7 and spec.nominal == "fixed"
    (unc,) = spec.uncertain
    assert (unc.name, unc.group, unc.field, unc.nominal) == ("load.m", "load", "m", 1e4)
    assert unc.distribution.kind == "uniform" and unc.distribution.relative
    assert spec.thresholds.tracking_Me_deg == 0.5 and spec.thresholds.sync_Me_mm == 2.0
    assert [s.name for s in spec.scenarios] == [DEFAULT_SCENARIO]
    assert [v.name for v in spec.variants] == [DEFAULT_VARIANT]
    assert spec.n_runs == 400 and len(spec.tasks()) == 400
    assert spec.chunk == default_chunk(400) == MAX_CHUNK
    assert spec.sample_time is None and not spec.sampled


def test_tasks_are_sample_major():
    spec = load_spec(_with("campaign/cases", [1, 2]))
    keys = [(t.sample, t.controller, t.case) for t in spec.tasks()[:5]]
    assert keys == [(0, "RISE-NN-TAS", 1), (0, "RISE-NN-TAS", 2), (0, "PID-CC", 1),
                    (0, "PID-CC", 2), (1, "RISE-NN-TAS", 1)]


def test_all_controllers_scenarios_variants_and_faults():
    data = _with("campaign/controllers", "all")
    data["faults"] = {"bulk_modulus": {"drop": 0.3}}
    data["scenarios"] = {"healthy": {}, "leak1": {"leakage": {"cylinder": 1, "factor": 4}},
                         "off": {"pump_stuck": {"cylinder": 2, "enabled": False}}}
    data["variants"] = {"paper": {}, "tight": {"rtol": 1e-7}}
    spec = load_spec(data)
    assert len(spec.controllers) == 4
    faults = {s.name: [f.kind for f in s.faults] for s in spec.scenarios}
    assert faults == {"healthy": ["bulk_modulus"], "leak1": ["bulk_modulus", "leakage"],
                      "off": ["bulk_modulus"]}
    assert spec.variant("tight").as_kwargs() == {"rtol": 1e-7}
    assert spec.n_runs == 200 * 3 * 2 * 4
    assert spec.scenario("leak1").describe() == "bulk_modulus(drop=0.3); leakage(cylinder=1, " \
                                                "factor=4)"


def test_fingerprint_follows_the_content_not_the_source(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text(ISSUE_EXAMPLE, encoding="utf-8")
    a, b = load_spec(path), load_spec(ISSUE_EXAMPLE.replace("seed = 7", "seed = 8"))
    assert a.fingerprint() == load_spec(ISSUE_EXAMPLE).fingerprint() != b.fingerprint()
    assert a.name == "a" and a.source == str(path)


def test_base_parameter_file_is_relative_to_the_spec(tmp_path):
    (tmp_path / "plant.toml").write_text("[load]\nm = 12000.0\n", encoding="utf-8")
    spec_path = tmp_path / "c.toml"
    spec_path.write_text(ISSUE_EXAMPLE.replace("seed = 7", 'seed = 7\nparams = "plant.toml"'),
                         encoding="utf-8")
    spec = load_spec(spec_path)
    assert spec.base.load.m == 12000.0 and spec.uncertain[0].nominal == 12000.0


BAD = [
    # (change, key named in the message, reason fragment)
    (("campaign", None), "campaign", "required"),
    (("campaign/samples", None), "campaign.samples", "required"),
    (("campaign/speed", 3), "campaign.speed", "unknown key"),
    (("bogus", {}), "bogus", "unknown key"),
    (("campaign/samples", 0), "campaign.samples", "outside [1, 100000]"),
    (("campaign/samples", 2.5), "campaign.samples", "integer"),
    (("campaign/samples", True), "campaign.samples", "integer"),
    (("campaign/seed", -1), "campaign.seed", ">= 0"),
    (("campaign/controllers", ["LQR"]), "campaign.controllers", "not one of"),
    (("campaign/controllers", []), "campaign.controllers", "non-empty"),
    (("campaign/controllers", ["PID-CC", "PID-CC"]), "campaign.controllers", "twice"),
    (("campaign/cases", [3]), "campaign.cases", "not a case"),
    (("campaign/cases", "1"), "campaign.cases", "array"),
    (("campaign/nominal", "exact"), "campaign.nominal", "not one of"),
    (("campaign/t_final", -1.0), "campaign.t_final", "outside"),
    (("campaign/t_final", "10"), "campaign.t_final", "has type str"),
    (("campaign/chunk", 0), "campaign.chunk", ">= 1"),
    (("campaign/params", "/nonexistent/plant.toml"), "campaign.params", "cannot read"),
    (("uncertain", {"load.mass": {"distribution": "uniform", "low": 1, "high": 2}}),
     'uncertain."load.mass"', "not a parameter"),
    (("uncertain", {"engine.m": {"distribution": "uniform", "low": 1, "high": 2}}),
     'uncertain."engine.m"', "not a parameter"),
    (("uncertain", {"m": {"distribution": "uniform", "low": 1, "high": 2}}),
     "uncertain.m", "not a parameter"),
    (("uncertain", {"twist.l": {"distribution": "uniform", "low": 2.3, "high": 2.5}}),
     'uncertain."twist.l"', "cannot be sampled"),
    (("uncertain", {"mechanism.L6": {"distribution": "uniform", "low": 4, "high": 5}}),
     'uncertain."mechanism.L6"', "cannot be sampled"),
    (("uncertain", {"collision.law": {"distribution": "uniform", "low": 0, "high": 1}}),
     'uncertain."collision.law"', "not numeric"),
    (("uncertain/load.m/distribution", "cauchy"), 'uncertain."load.m".distribution',
     "not one of"),
    (("uncertain/load.m/distribution", None), 'uncertain."load.m".distribution', "required"),
    (("uncertain/load.m/high", None), 'uncertain."load.m".high', "required"),
    (("uncertain/load.m/high", -0.2), 'uncertain."load.m".high', "must exceed low"),
    (("uncertain/load.m/low", "small"), 'uncertain."load.m".low', "expected a number"),
    (("uncertain/load.m/sd", 0.1), 'uncertain."load.m".sd', "unknown key"),
    (("uncertain/load.m/relative", "yes"), 'uncertain."load.m".relative', "true or false"),
    (("uncertain/load.m/low", -1.5), 'uncertain."load.m"', "outside the allowed range"),
    (("uncertain/load.m/relative", None), 'uncertain."load.m"', "outside the allowed range"),
    (("uncertain/load.m", {"distribution": "normal", "sd": 0.5, "relative": True}),
     'uncertain."load.m"', "use truncnormal"),
    (("uncertain/load.m", {"distribution": "normal", "sd": 100.0}),
     'uncertain."load.m".mean', "required when relative = false"),
    (("uncertain/load.m", {"distribution": "normal", "sd": -1.0, "mean": 1e4}),
     'uncertain."load.m".sd', "positive"),
    (("uncertain/load.m", {"distribution": "truncnormal", "sd": 0.1, "relative": True}),
     'uncertain."load.m"', "needs low, high or both"),
    (("uncertain/load.m", {"distribution": "truncnormal", "sd": 0.01, "low": 0.5, "high": 0.6,
                           "relative": True}),
     'uncertain."load.m"', "holds no probability"),
    (("uncertain/load.m", {"distribution": "lognormal", "sigma": 0.0, "relative": True}),
     'uncertain."load.m".sigma', "outside (0, 2]"),
    (("uncertain/fluid.replenish", {"distribution": "uniform", "low": 0.5, "high": 1.5}),
     'uncertain."fluid.replenish"', "outside the allowed range"),
    (("correlation", {"parameters": ["load.m", "load.J"], "rho": 0.5}), "correlation",
     "array of tables"),
    (("correlation", [{"parameters": ["load.m", "load.J"], "rho": 0.5}]),
     "correlation[0].parameters", "not an uncertain parameter"),
    (("thresholds/tracking_Me_deg", -0.5), "thresholds.tracking_Me_deg", "outside"),
    (("thresholds/tracking_Me", 0.5), "thresholds.tracking_Me", "unknown key"),
    (("thresholds/relief_open", 1), "thresholds.relief_open", "true or false"),
    (("faults", {"leakage": {"cylinder": 3, "factor": 2.0}}), "faults.leakage.cylinder",
     "not a cylinder"),
    (("faults", {"leakage": {"cylinder": 1}}), "faults.leakage.factor", "required"),
    (("faults", {"leakage": {"cylinder": 1, "factor": -2.0}}), "faults.leakage.factor",
     "outside"),
    (("faults", {"pump": {"cylinder": 1, "displacement": 1.5}}), "faults.pump.displacement",
     "outside"),
    (("faults", {"bulk_modulus": {"drop": 1.0}}), "faults.bulk_modulus.drop", "outside"),
    (("faults", {"com_error": {"fraction": 2.0}}), "faults.com_error",
     "allocation factor"),
    (("faults", {"cavitation": {"size": 1}}), "faults.cavitation", "unknown fault"),
    (("faults", {"leakage": {"cylinder": 1, "factor": 2, "when": 3}}),
     "faults.leakage.when", "unknown key"),
    (("faults", {"pump": {"cylinder": 1, "displacement": 0.5},
                 "pump_stuck": {"cylinder": 1}}), "faults.pump_stuck", "sets faults.pump1"),
    (("scenarios", {}), "scenarios", "empty"),
    (("scenarios", {"bad name": {}}), "scenarios.bad name", "not a name"),
    (("scenarios", {"a": {"leakage": {"cylinder": 2, "factor": 0.5, "enabled": "no"}}}),
     "scenarios.a.leakage.enabled", "true or false"),
    (("variants", {"v": {"params": 1}}), "variants.v.params", "set by the campaign"),
    (("variants", {"v": {"turbo": True}}), "variants.v.turbo", "not a keyword argument"),
    (("variants", {"v": {"controllers": "RISE-TAS"}}), "variants.v.controllers",
     "non-empty array"),
    (("variants", {"v": {"controllers": []}}), "variants.v.controllers", "non-empty array"),
    (("variants", {"v": {"controllers": ["RISE-TAS"]}}), "variants.v.controllers",
     "'RISE-TAS' is not a controller of the campaign (campaign.controllers: RISE-NN-TAS, "
     "PID-CC)"),
    (("variants", {"v": {"controllers": ["PID-CC", "PID-CC"]}}), "variants.v.controllers",
     "listed twice"),
    (("variants", {"v": {"controllers": [1]}}), "variants.v.controllers", "expected a string"),
    (("checks", {"lambda": True}), "checks.lambda", "unknown key"),
]


@pytest.mark.parametrize("change, key, reason", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_bad_specs_name_the_key_and_the_reason(change, key, reason):
    with pytest.raises(ParameterError) as exc:
        load_spec(_with(*change))
    msg = str(exc.value)
    # the spec's own checks say "key: why", the package's validators "key = value ..."
    assert f"{key}:" in msg or f"{key} =" in msg, msg
    assert reason in msg, msg


def test_a_leak_fault_on_a_sampled_leak_factor_is_refused():
    data = _with("uncertain/faults.leak1", {"distribution": "uniform", "low": 1, "high": 3})
    data["faults"] = {"leakage": {"cylinder": [1, 2], "factor": 2.0}}
    with pytest.raises(ParameterError, match=r"faults\.leakage: sets faults\.leak1, which is "
                                             r"an uncertain parameter"):
        load_spec(data)


def test_a_correlation_matrix_that_is_not_positive_definite_is_refused():
    data = copy.deepcopy(GOOD)
    for name in ("load.J", "load.L8"):
        data["uncertain"][name] = {"distribution": "uniform", "low": -0.02, "high": 0.02,
                                   "relative": True}
    data["correlation"] = [{"parameters": ["load.m", "load.J"], "rho": 0.9},
                           {"parameters": ["load.J", "load.L8"], "rho": 0.9},
                           {"parameters": ["load.m", "load.L8"], "rho": -0.9}]
    with pytest.raises(ParameterError, match=r"correlation: the correlation matrix of load\.m, "
                                             r"load\.J, load\.L8 is not positive definite"):
        load_spec(data)
    data["correlation"][2]["rho"] = 0.8
    spec = load_spec(data)
    assert spec.correlation[0][1] == 0.9 and spec.correlation[2][0] == 0.8
    data["correlation"].append({"parameters": ["load.J", "load.m"], "rho": 0.1})
    with pytest.raises(ParameterError, match=r"correlation\[3\]\.parameters: load\.J and "
                                             r"load\.m already correlated"):
        load_spec(data)
    data["correlation"][3] = {"parameters": ["load.m", "load.m"], "rho": 0.1}
    with pytest.raises(ParameterError, match="twice"):
        load_spec(data)
    data["correlation"][3] = {"parameters": ["load.m", "load.J"], "rho": 1.0}
    with pytest.raises(ParameterError, match=r"correlation\[3\]\.rho: 1\.0 is outside"):
        load_spec(data)


def test_files_that_are_not_utf8_or_not_toml(tmp_path):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(ISSUE_EXAMPLE.replace("# uniform", "# \u00e9").encode("latin-1"))
    with pytest.raises(ParameterError, match=r"latin1\.toml' is not UTF-8 text \(byte 0xe9"):
        load_spec(bad)
    broken = tmp_path / "broken.toml"
    broken.write_text("[campaign\nsamples = 3\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="malformed TOML"):
        load_spec(broken)
    with pytest.raises(ParameterError, match="cannot read campaign spec"):
        load_spec(tmp_path / "missing.toml")
    with pytest.raises(ParameterError, match="path, TOML text or a dict"):
        load_spec(42)


def test_a_file_error_names_the_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(ISSUE_EXAMPLE.replace("samples = 200", "samples = -3"), encoding="utf-8")
    with pytest.raises(ParameterError, match=r"c\.toml: campaign spec: campaign\.samples = -3 "
                                             r"is outside \[1, 100000\]"):
        load_spec(path)


@pytest.mark.parametrize("text, fragment", [
    (ISSUE_EXAMPLE.replace("samples = 200", "samples = 0"), "campaign.samples"),
    (ISSUE_EXAMPLE + '\n[variants.v]\ncontrollers = ["RFC-TAS"]\n',
     "variants.v.controllers: 'RFC-TAS' is not a controller of the campaign"),
    (ISSUE_EXAMPLE.replace('"load.m"', '"load.mass"'), "not a parameter"),
    ("\u00e9".encode("latin-1"), "not UTF-8"),
])
def test_cli_refuses_a_bad_spec_with_one_line_and_status_2(tmp_path, capsys, text, fragment):
    path = tmp_path / "bad.toml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    status = cli.main(["campaign", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert err.startswith("erectctl: error:") and "\n" not in err and fragment in err
    assert not (tmp_path / "out").exists()


def test_cli_refuses_bad_arguments(tmp_path, capsys):
    for argv in (["campaign"], ["campaign", "x.toml", "--workers", "0"],
                 ["campaign", "x.toml", "--workers", "two"]):
        with pytest.raises(SystemExit) as exc:
            cli.main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert "error:" in err and "\n" not in err
    assert cli.main(["campaign", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_the_defaults_of_a_spec_are_those_of_the_base_plant():
    spec = load_spec(GOOD)
    assert spec.base == Parameters()
    assert math.isclose(spec.uncertain[0].frozen().mean(), 1e4)


def test_a_variant_can_set_an_option_of_the_paper_controllers():
    data = _with("campaign/controllers", ["RISE-NN-TAS", "RISE-TAS"])
    data["variants"] = {"paper": {}, "adaptive": {"allocation": "adaptive", "rtol": 1e-6}}
    spec = load_spec(data)
    adaptive = spec.variant("adaptive")
    assert adaptive.controller_options() == {"allocation": "adaptive"}
    assert adaptive.as_kwargs() == {"rtol": 1e-6}
    assert spec.variant("paper").controller("RISE-TAS", None) == "RISE-TAS"
    ctrl = adaptive.controller("RISE-TAS", None)
    assert ctrl.info["allocation"] == "adaptive" and ctrl.name.endswith("+AA")
    data["campaign"]["controllers"] = ["RISE-TAS", "RFC-TAS"]
    with pytest.raises(ParameterError, match=r"variants\.adaptive: not for RFC-TAS"):
        load_spec(data)


def test_gain_files_are_relative_to_the_spec_and_a_bad_one_names_its_key(tmp_path):
    (tmp_path / "soft.toml").write_text("[pid]\nkP = 20.0\n", encoding="utf-8")
    (tmp_path / "bad.toml").write_text("[pid]\nkP = -1.0\n", encoding="utf-8")
    spec_path = tmp_path / "c.toml"
    text = ISSUE_EXAMPLE.replace("seed = 7", 'seed = 7\ngains = "soft.toml"')
    spec_path.write_text(text + '\n[variants.paper]\n\n[variants.soft]\ngains = "soft.toml"\n',
                         encoding="utf-8")
    spec = load_spec(spec_path)
    assert spec.gains.pid.kP == 20.0 and spec.variant("soft").gains.pid.kP == 20.0
    assert spec.variant("paper").gains is None
    ctrl, kwargs = spec.variant("paper").simulate_arguments("PID-CC", None, spec.gains)
    assert ctrl == "PID-CC" and kwargs["gains"] is spec.gains
    assert spec.as_dict()["gains"]["pid"]["kP"] == 20.0
    assert "gains" not in load_spec(ISSUE_EXAMPLE).as_dict()
    spec_path.write_text(ISSUE_EXAMPLE.replace("seed = 7", 'seed = 7\ngains = "bad.toml"'),
                         encoding="utf-8")
    with pytest.raises(ParameterError, match=r"campaign\.gains: .*bad\.toml.*pid\.kP"):
        load_spec(spec_path)
    spec_path.write_text(ISSUE_EXAMPLE + '\n[variants.x]\ngains = "missing.toml"\n',
                         encoding="utf-8")
    with pytest.raises(ParameterError, match=r"variants\.x\.gains: .*missing\.toml"):
        load_spec(spec_path)


def test_a_variant_runs_a_subset_of_the_controllers():
    data = _with("campaign/controllers", ["RISE-NN-TAS", "RISE-TAS", "RFC-TAS"])
    data["campaign"]["samples"] = 3
    data["variants"] = {"paper": {}, "adaptive": {"allocation": "adaptive",
                                                  "controllers": ["RISE-TAS", "RISE-NN-TAS"]}}
    spec = load_spec(data)
    # the campaign's order, whatever the variant's
    assert spec.variant_controllers("adaptive") == ("RISE-NN-TAS", "RISE-TAS")
    assert spec.variant_controllers("paper") == spec.controllers
    assert spec.n_runs == len(spec.tasks()) == 3 * (3 + 2)
    keys = [(t.sample, t.variant, t.controller) for t in spec.tasks()[:6]]
    assert keys == [(0, "paper", "RISE-NN-TAS"), (0, "paper", "RISE-TAS"),
                    (0, "paper", "RFC-TAS"), (0, "adaptive", "RISE-NN-TAS"),
                    (0, "adaptive", "RISE-TAS"), (1, "paper", "RISE-NN-TAS")]
    assert spec.as_dict()["variants"][1]["controllers"] == ["RISE-NN-TAS", "RISE-TAS"]
    assert "controllers" not in spec.as_dict()["variants"][0]
    # the subset is in the fingerprint; "all" or every controller is no subset
    fewer = copy.deepcopy(data)
    fewer["variants"]["adaptive"]["controllers"] = ["RISE-TAS"]
    assert load_spec(fewer).fingerprint() != spec.fingerprint()
    plain = copy.deepcopy(data)
    plain["variants"] = {"paper": {}, "tight": {"rtol": 1e-7}}
    every = copy.deepcopy(plain)
    every["variants"]["tight"]["controllers"] = ["RFC-TAS", "RISE-TAS", "RISE-NN-TAS"]
    named_all = copy.deepcopy(plain)
    named_all["variants"]["tight"]["controllers"] = "all"
    assert (load_spec(plain).fingerprint() == load_spec(every).fingerprint()
            == load_spec(named_all).fingerprint())
    assert load_spec(every).variant("tight").controllers is None
    # without the subset, the controller option is refused for RFC-TAS
    del data["variants"]["adaptive"]["controllers"]
    with pytest.raises(ParameterError, match=r"variants\.adaptive: not for RFC-TAS.*"
                                             r"controllers = \[\.\.\.\]"):
        load_spec(data)
