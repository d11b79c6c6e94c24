"""The assumption sweeps: the spec features they use (plant changes of a scenario, a
variant's inline gains), the reading of the network output's units, and the comparison
report's section "What our assumptions decide" (its axis, claims and ranges)."""

import json

import numpy as np
import pytest

from erectctl import ParameterError, Parameters, campaign
from erectctl._io import OutputSet
from erectctl.campaign import load_spec
from erectctl.cli.simulate import assumption_entries
from erectctl.controllers.gainfile import GainSet
from erectctl.controllers.gains import NN_UNITS, Gains, controller_vector
from erectctl.controllers.nominal import nominal_parameters
from erectctl.controllers.rise import RISE_FIXED_STATES, rise_law
from erectctl.reports.assumptions import (CLAIMS, assumption_axis, assumption_data,
                                          assumption_lines, claim_range, claim_verdicts,
                                          write_assumption_figures, TIE_RELATIVE)
from erectctl.reports.overview import load_campaign
from erectctl.reports.studies import DIVERGED_DEG

HEAD = """
[campaign]
controllers = "all"
cases = [1]
samples = 1
seed = 0
t_final = 1.0
"""


# ---------------------------------------------------------------------------
# The spec features
# ---------------------------------------------------------------------------

def test_plant_changes_and_inline_gains_parse():
    spec = load_spec(HEAD + """
[scenarios.fc.plant]
"cylinder.Fc1" = 5000
"cylinder.Fc2" = 5000
[variants.paper]
[variants.g500]
gains = {gamma = 500, pid = {kP = 50}}
""")
    fc = spec.scenario("fc")
    assert fc.plant == (("cylinder.Fc1", 5000.0), ("cylinder.Fc2", 5000.0))
    base = fc.base_parameters(spec.base)
    assert (base.cylinder.Fc1, base.cylinder.Fc2) == (5000.0, 5000.0)
    g = spec.variant("g500").resolve_gains(None)
    assert (g.rise.gamma, g.pid.kP, g.rise.k1) == (500.0, 50.0, Gains().k1)
    # the changes apply on top of the campaign's gains (erectctl campaign --gains)
    g = spec.variant("g500").resolve_gains(GainSet(rise=Gains(k1=12.0)))
    assert (g.rise.k1, g.rise.gamma) == (12.0, 500.0)
    assert spec.variant("paper").resolve_gains(None) is None
    assert spec.as_dict()["variants"][1]["set_gains"] == {"pid.kP": 50, "rise.gamma": 500}


def test_specs_without_the_features_keep_their_fingerprint():
    d = load_spec(HEAD).as_dict()
    assert "plant" not in d["scenarios"][0] and "set_gains" not in d["variants"][0]


@pytest.mark.parametrize("body, words", [
    ('[scenarios.a.plant]\n"pump.u_max" = -1.0', ["scenarios.a.plant", "pump.u_max", "-1"]),
    ('[scenarios.a.plant]\n"pump.nope" = 1.0', ["scenarios.a.plant.\"pump.nope\"", "u_max"]),
    ('[scenarios.a.plant]\n"pump.u_max" = "x"', ["\"pump.u_max\"", "expected a number"]),
    ('[scenarios.a.plant]\n"faults.leak1" = 2.0', ["faults.leak1", "leakage"]),
    ('[scenarios.a.plant]\n"mechanism.L6" = 2.0', ["mechanism.L6", "derived"]),
    ('[scenarios.a]\nplant = {}', ["scenarios.a.plant", "empty"]),
    ('[uncertain."load.m"]\ndistribution = "uniform"\nlow = -0.1\nhigh = 0.1\nrelative = true\n'
     '[scenarios.a.plant]\n"load.m" = 9000.0', ["\"load.m\"", "uncertain"]),
    ('[variants.g]\ngains = {gamma = -5}', ["variants.g.gains", "gamma", "-5"]),
    ('[variants.g]\ngains = {nope = 5}', ["variants.g.gains", "rise.nope"]),
    ('[variants.g]\ngains = {nn_units = "x"}', ["variants.g.gains", "nn_units", "'si'"]),
    ('[variants.g]\ngains = {pid = {k1 = 5}}', ["variants.g.gains", "pid.k1"]),
    ('[variants.g]\ngains = {}', ["variants.g.gains", "empty"]),
    ('[variants.g]\ngains = {gamma = [1, 2]}', ["variants.g.gains.gamma", "an array"]),
])
def test_bad_plant_changes_and_inline_gains_are_refused(body, words):
    with pytest.raises(ParameterError) as err:
        load_spec(HEAD + body)
    for w in words:
        assert w in str(err.value)


def _tiny(tmp_path, body, name="tiny"):
    out = tmp_path / name
    spec = load_spec(HEAD.replace("[campaign]\n", f'[campaign]\nname = "{name}"\n') + body)
    campaign.run(spec, out, workers=1, progress=False, report=False)
    return out


def test_a_scenario_plant_change_reaches_the_plant(tmp_path):
    # the first second needs about 1.2 V: a 0.5 V limit saturates the pumps and the
    # tracking suffers; at 20 V nothing saturates
    out = _tiny(tmp_path, """
[scenarios.low.plant]
"pump.u_max" = 0.5
[scenarios.high.plant]
"pump.u_max" = 20.0
""")
    table = load_campaign(out)["table"]
    rows = table[table.controller == "RISE-TAS"].set_index("scenario")
    assert rows.loc["low", "pump_saturation_s"] > 0.0 == rows.loc["high", "pump_saturation_s"]
    assert rows.loc["low", "tracking_Me"] > 10 * rows.loc["high", "tracking_Me"]


def test_inline_gamma_zero_switches_the_network_off(tmp_path):
    # Gamma = 0: the weights stay at zero, RISE-NN-TAS is RISE-TAS (up to the solver's
    # steps, which the extra states change: 1.7e-4 of M_e measured on the limited charge
    # supply, within the engine's rtol-driven spread); with the paper's Gamma the network
    # acts, by over a hundred times more
    out = _tiny(tmp_path, "[variants.paper]\n[variants.off]\ngains = {gamma = 0.0}\n")
    t = load_campaign(out)["table"].set_index(["variant", "controller"])["tracking_Me"]
    off = abs(t[("off", "RISE-NN-TAS")] / t[("off", "RISE-TAS")] - 1.0)
    paper = abs(t[("paper", "RISE-NN-TAS")] / t[("paper", "RISE-TAS")] - 1.0)
    assert off < 1e-3 and paper > 100 * off


# ---------------------------------------------------------------------------
# The units of the network output
# ---------------------------------------------------------------------------

def test_nn_units_is_validated():
    assert Gains().nn_units == "normalised" == NN_UNITS[0]
    with pytest.raises(ParameterError, match="gains.nn_units = 'N'"):
        Gains(nn_units="N")


def test_si_reading_puts_the_network_output_into_the_thrust_unscaled():
    nominal = nominal_parameters(Parameters())
    vec = {u: controller_vector(Gains(nn_units=u), nominal) for u in NN_UNITS}
    n = int(vec["si"][11])
    xc = np.zeros(RISE_FIXED_STATES + n)
    xc[RISE_FIXED_STATES:] = np.linspace(0.5, 2.0, n)        # some learnt weights
    ref = np.array([0.3, 0.05, 0.01, 0.0])
    meas = np.array([0.301, 0.051, 12e6, 1e6, 12e6, 1e6])
    out = {u: rise_law(xc, ref, meas, vec[u])[0] for u in NN_UNITS}
    nn = out["si"][4]                               # W_hat^T h [N] read literally
    jbar0 = out["normalised"][4] / nn               # J0 / tau [kg m]
    assert 1e4 < jbar0 < 1e6
    # the thrusts differ by exactly the network term's scaling: (Jbar0 - 1) W_hat^T h
    assert out["si"][0] - out["normalised"][0] == pytest.approx((jbar0 - 1.0) * nn, rel=1e-9)


# ---------------------------------------------------------------------------
# The claims and their ranges (synthetic data)
# ---------------------------------------------------------------------------

def _m(nn, rt, rfc, pid, sync=(0.1, 0.2, 0.3, 0.4)):
    names = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC")
    return {c: {"tracking": {"Me": t, "mu": t / 2, "sigma": t / 3},
                "sync": {"Me": s, "mu": s / 2, "sigma": s / 3}}
            for c, t, s in zip(names, (nn, rt, rfc, pid), sync)}


def test_claims_on_synthetic_metrics():
    v = claim_verdicts(_m(0.01, 0.02, 0.1, 1.5))
    assert all(v.values())
    v = claim_verdicts(_m(12.0, 0.02, 0.1, 1.5, sync=(14.0, 0.7, 0.4, 1.6)))
    assert not any((v["tracks_best"], v["syncs_best"], v["rank_Me"], v["tas_sync"],
                    v["survives"]))
    # at the divergence threshold it still survives; just above, not
    assert claim_verdicts(_m(DIVERGED_DEG, 2, 3, 4))["survives"]
    assert not claim_verdicts(_m(DIVERGED_DEG * 1.001, 2, 3, 4))["survives"]
    # a controller missing: the ranking is not judged, survival still is
    m = _m(0.01, 0.02, 0.1, 1.5)
    del m["PID-CC"]
    v = claim_verdicts(m)
    assert v["rank_Me"] is None and v["tas_sync"] is None and v["survives"] is True
    assert {c.key for c in CLAIMS} == set(v)


def test_a_difference_within_the_tie_tolerance_decides_no_ranking():
    """Under the SI reading RISE-NN-TAS and RISE-TAS agree to six digits: the order of
    the seventh does not make RISE-NN-TAS the better one."""
    tie = claim_verdicts(_m(0.032973, 0.032973 * (1.0 + 1e-6), 0.1, 1.5))
    assert not tie["tracks_best"] and not tie["rank_Me"]
    clear = claim_verdicts(_m(0.032973, 0.032973 * (1.0 + 3.0 * TIE_RELATIVE), 0.1, 1.5))
    assert clear["tracks_best"] and clear["rank_Me"]


def test_claim_range_texts():
    r = claim_range([8, 9, 10, 11, 12], [False, False, True, True, False], unit="V")
    assert r == {"holds": 2, "judged": 5,
                 "text": "holds at 10 to 11 V (2 of 5 values); fails at 8 to 9, 12 V"}
    assert claim_range([1, 2], [True, True])["text"] == "holds at all 2 values (1 to 2)"
    assert claim_range([1, 2], [False, False])["text"] == \
        "holds nowhere (0 of 2 values: 1 to 2)"
    assert claim_range([1, 2, 3], [True, None, True])["text"] == \
        "holds at all 2 values (1, 3)"              # 2 not judged: no range over it
    assert claim_range([1], [None])["text"] == "not judged"
    r = claim_range(["normalised", "si"], [False, True], numeric=False)
    assert r["text"] == "holds at si (1 of 2 values); fails at normalised"


def _spec(scenarios, variants, base=None):
    return {"name": "x", "scenarios": scenarios, "variants": variants,
            "base": base or {"pump": {"u_max": 10.0}, "cylinder": {"Fc1": 2500.0}}}


def test_axis_of_plant_sweeps_and_gain_sweeps():
    ax = assumption_axis(_spec([{"name": f"u{v}", "plant": {"pump.u_max": v}}
                                for v in (12.0, 9.0, 10.0)], [{"name": "paper"}]))
    assert ax["keys"] == ["pump.u_max"] and ax["ours"] == 10.0 and ax["numeric"]
    assert [p[0] for p in ax["points"]] == [9.0, 10.0, 12.0]
    # two keys that move together are one axis; ours is the point where both are ours
    base = {"cylinder": {"Fc1": 2500.0, "Fc2": 1800.0}}
    ax = assumption_axis(_spec([{"name": f"f{v}", "plant": {"cylinder.Fc1": v,
                                                             "cylinder.Fc2": 0.72 * v}}
                                for v in (0.0, 2500.0, 5000.0)], [{"name": "paper"}], base))
    assert ax["title"] == "cylinder.Fc1 (with cylinder.Fc2)" and ax["ours"] == 2500.0
    ax = assumption_axis(_spec([{"name": f"f{v}", "plant": {"cylinder.Fc1": v,
                                                             "cylinder.Fc2": v}}
                                for v in (0.0, 2500.0)], [{"name": "paper"}], base))
    assert ax["ours"] is None          # Fc2 = 2500 is not ours (1800)
    # a key set to one value at every point is fixed, not swept
    ax = assumption_axis(_spec([{"name": f"f{v}", "plant": {"cylinder.Fc1": v,
                                                             "pump.u_max": 12.0}}
                                for v in (0.0, 5000.0)], [{"name": "paper"}]))
    assert ax["keys"] == ["cylinder.Fc1"] and ax["fixed"] == {"pump.u_max": 12.0}
    assert ax["title"] == "cylinder.Fc1 (pump.u_max = 12)"
    # gain variants, a string axis, a point off the axis
    ax = assumption_axis(_spec([{"name": "baseline"}], [
        {"name": "n", "set_gains": {"rise.nn_units": "normalised"}},
        {"name": "s", "set_gains": {"rise.nn_units": "si"}},
        {"name": "m", "set_gains": {"rise.k2": 202.5}, "controllers": ["RISE-TAS"]}]))
    assert ax["keys"] == ["gains.rise.nn_units"] and not ax["numeric"]
    assert [p[0] for p in ax["points"]] == ["normalised", "si"] and ax["ours"] == "normalised"
    assert ax["others"] == [("baseline", "m", {"gains.rise.k2": 202.5})]


@pytest.mark.parametrize("scenarios, words", [
    ([{"name": "a"}], "sweeps no assumption"),
    ([{"name": "a", "plant": {"cylinder.Fc1": 1.0, "cylinder.Fc2": 1.0}},
      {"name": "b", "plant": {"cylinder.Fc1": 2.0, "cylinder.Fc2": 2.0}},
      {"name": "c", "plant": {"cylinder.Fc1": 2.0, "cylinder.Fc2": 3.0}}], "move together"),
    ([{"name": "a", "plant": {"pump.u_max": 1.0}},
      {"name": "b", "plant": {"pump.u_max": 1.0}}], "does not sweep"),
])
def test_axis_refuses_what_is_not_one_assumption(scenarios, words):
    with pytest.raises(ParameterError, match=words):
        assumption_axis(_spec(scenarios, [{"name": "paper"}]))


# ---------------------------------------------------------------------------
# The section from a tiny campaign
# ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    """A u_max sweep of 1 s runs: 2, 10 and 20 V, the four controllers, case 1."""
    return _tiny(tmp_path_factory.mktemp("sweep"),
                 "".join(f'[scenarios.u{v:g}.plant]\n"pump.u_max" = {v!r}\n'
                         for v in (20.0, 10.0, 2.0)), name="assumptions_tiny")


def test_section_data_from_a_tiny_campaign(tmp_path, tiny_sweep):
    camp = load_campaign(tiny_sweep)
    data = assumption_data(camp)
    assert data["axis"]["keys"] == ["pump.u_max"] and data["unit"] == "V"
    assert data["axis"]["ours"] == Parameters().pump.u_max
    assert [p["value"] for p in data["points"]] == [2.0, 10.0, 20.0]
    table = camp["table"].set_index(["scenario", "controller"])
    for p in data["points"]:
        for c, m in p["metrics"].items():     # one sample: the median is the run
            assert m["tracking"]["Me"] == table.loc[(p["scenario"], c), "tracking_Me"]
            assert m["sync"]["Me"] == table.loc[(p["scenario"], c), "sync_Me"]
        assert p["verdicts"] == claim_verdicts(p["metrics"])
    for claim in CLAIMS:
        r = data["ranges"][(claim.key, 1)]
        flags = [p["verdicts"][claim.key] for p in data["points"]]
        assert r["holds"] == sum(flags) and r["judged"] == 3
        ours = [p for p in data["points"] if p["value"] == 10.0][0]
        assert data["at_ours"][(claim.key, 1)] == ours["verdicts"][claim.key]
    study = [dict(data, spec="campaigns/assumptions_tiny.toml", state="ok"),
             {"name": "assumptions_gone", "spec": "campaigns/assumptions_gone.toml",
              "folder": tmp_path / "gone", "state": "missing"}]
    with OutputSet(tmp_path / "rep") as output:
        figs = write_assumption_figures(study, tmp_path / "rep" / "figures", output=output)
    assert (tmp_path / "rep" / "figures" / "assumption_tiny.png").stat().st_size > 1000
    text = "\n".join(assumption_lines(study, {k: p.relative_to(tmp_path / "rep")
                                              for k, p in figs.items()}))
    assert "](figures/assumption_tiny.png)" in text
    assert data["ranges"][("survives", 1)]["text"] in text
    assert "assumptions_gone" in text and "has not been run" in text


def test_compare_finds_the_specs_and_the_state_of_their_folders(tmp_path):
    specs = tmp_path / "campaigns"
    specs.mkdir()
    for name in ("assumptions_a", "assumptions_b", "assumptions_c", "other"):
        (specs / f"{name}.toml").write_text(HEAD + '[scenarios.u.plant]\n"pump.u_max" = 9.0\n')
    out = tmp_path / "reports"
    for name, fp in (("assumptions_a", load_spec(specs / "assumptions_a.toml").fingerprint()),
                     ("assumptions_b", "0" * 64)):
        (out / "campaigns" / name).mkdir(parents=True)
        (out / "campaigns" / name / "campaign.json").write_text(json.dumps({"fingerprint": fp}))
    states = {e["name"]: e["state"] for e in assumption_entries(specs, out)}
    assert states == {"assumptions_a": "ok", "assumptions_b": "stale",
                      "assumptions_c": "missing"}
    (specs / "assumptions_d.toml").write_text(HEAD + '[scenarios.u.plant]\n"pump.u_max" = 0\n')
    with pytest.raises(ParameterError, match="assumptions_d.toml.*pump.u_max"):
        assumption_entries(specs, out)


def test_committed_assumption_specs_load_and_sweep_one_value():
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[1] / "campaigns"
    specs = sorted(root.glob("assumptions_*.toml"))
    assert len(specs) >= 5
    for path in specs:
        spec = load_spec(path)
        axis = assumption_axis(spec.as_dict())
        assert axis["ours"] in [p[0] for p in axis["points"]], path.name


def test_docs_state_the_equivalent_integral_gains_of_both_readings():
    """docs/model.md's ranges of Gamma sum h^2 (normalised) and Gamma sum h^2 / Jbar0 (SI)
    along both references, recomputed with the network, the gains and the nominal model."""
    import re

    from erectctl import simulate
    from erectctl.controllers.nn import network_input, paper_network, rbf_features
    from erectctl.model import packing as L
    from erectctl.model.kinematics import extension_and_lever_arm
    from helpers import REPO
    net, pn, g = paper_network(), nominal_parameters().packed(), Gains()
    norm, si, jb = [], [], []
    for case in (1, 2):
        s = simulate("RISE-TAS", case).signals
        for x, v, a in zip(s["x1d"][::50], s["dx1d"][::50], s["ddx1d"][::50]):
            h = rbf_features(network_input(x, v, a, net.offset, net.scale),
                             net.centres.ravel(), g.nn_width, net.n)
            tau = extension_and_lever_arm(x, pn[L.MECH_L1:L.MECH_L6 + 1])[1]
            norm.append(g.gamma * np.sum(h ** 2))
            jb.append(pn[L.LOAD_J] / tau)
            si.append(norm[-1] / jb[-1])
    text = " ".join((REPO / "docs" / "model.md").read_text(encoding="utf-8").split())
    m = re.search(r"Gamma sum_j h_j\^2: (\d+)-(\d+) 1/s\^2", text)
    assert (int(m[1]), int(m[2])) == (round(min(norm)), round(max(norm)))
    m = re.search(r"Jbar0 = ([\d.]+)-([\d.]+) 1/s\^2 \(Jbar0 = ([\d.e]+)-([\d.e]+) kg m\)", text)
    assert (float(m[1]), float(m[2])) == (round(min(si), 3), round(max(si), 3))
    assert (float(m[3]), float(m[4])) == (float(f"{min(jb):.2g}"), float(f"{max(jb):.2g}"))


def test_the_comparison_report_has_the_section_and_its_figure(tmp_path, tiny_sweep):
    from erectctl.reports import run_case, write_comparison
    entries = [{"name": "assumptions_tiny", "spec": "campaigns/assumptions_tiny.toml",
                "folder": tiny_sweep, "state": "ok"},
               {"name": "assumptions_old", "spec": "campaigns/assumptions_old.toml",
                "folder": tmp_path / "old", "state": "stale"}]
    path = write_comparison(tmp_path / "rep", runs=[run_case(1, t_final=2.0)], studies=False,
                            assumptions=entries)
    text = path.read_text(encoding="utf-8")
    section = text.split("## What our assumptions decide")[1].split("\n## ")[0]
    assert "![pump.u_max](figures/assumption_tiny.png)" in section
    assert (tmp_path / "rep" / "figures" / "assumption_tiny.png").is_file()
    assert "assumptions_old" in section and "stale" in section
    # the section comes before the checks of the claims, which it does not change
    assert text.index("## What our assumptions decide") < text.index("## Checks of the paper")
