"""The campaign report (erectctl.reports.robustness) from plain data: a made-up table,
summary and spec, no simulation.  Edge cases: several scenarios and variants, runs that
all failed, no uncertain parameter; the Spearman ranking."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from erectctl.campaign import load_spec, summarize
from erectctl.campaign.worker import METRIC_COLUMNS, columns
from erectctl.reports.document import Figure, Table, render_html, render_markdown
from erectctl.reports.robustness import build_robustness_report, sensitivity

SPEC = {
    "campaign": {"name": "made_up", "controllers": ["RISE-NN-TAS", "RISE-TAS", "PID-CC"],
                 "cases": [1, 2], "samples": 12, "seed": 1},
    "uncertain": {"load.m": {"distribution": "uniform", "low": -0.1, "high": 0.1,
                             "relative": True},
                  "load.B": {"distribution": "uniform", "low": -0.1, "high": 0.1,
                             "relative": True}},
    "scenarios": {"healthy": {}, "air": {"bulk_modulus": {"drop": 0.3}}},
    "variants": {"paper": {}, "tight": {"rtol": 1e-7}},
    "thresholds": {"tracking_Me_deg": 0.5},
}


def _table(spec, broken=()):
    """Rows whose tracking M_e grows with load.m (rho = 1) and ignores load.B."""
    from erectctl.campaign.sampling import sample_values
    values = sample_values(spec)
    rows = []
    scale = {"RISE-NN-TAS": 0.01, "RISE-TAS": 0.03, "PID-CC": 1.0}
    for i, task in enumerate(spec.tasks()):
        m, B = values[task.sample]
        row = {"run": i, "sample": task.sample, "scenario": task.scenario,
               "variant": task.variant, "controller": task.controller, "case": task.case,
               "load.m": m, "load.B": B}
        for name, kind in METRIC_COLUMNS:
            row[name] = {"float": 0.5, "bool": False, "str": "", "int": 100}[kind]
        row["tracking_Me"] = scale[task.controller] * m / 1e4
        row["sync_Me"] = 0.3 + 0.001 * task.sample
        row["peak_pressure_MPa"] = 6.0
        row["lambda_min"] = np.nan if task.controller == "PID-CC" else 3.18
        for key in ("beta_required", "beta_required_smooth", "beta_satisfied_smooth"):
            row[key] = np.nan
        if task.controller in broken:
            row.update(tracking_Me=np.nan, error="RuntimeError: integration failed")
        row["passed"] = row["error"] == "" and row["tracking_Me"] <= 0.5
        row["failed_checks"] = ("error" if row["error"] else
                                "" if row["passed"] else "tracking_Me_deg")
        rows.append(row)
    frame = pd.DataFrame(rows, columns=columns(spec))
    return frame.astype({"passed": bool, "relief_open": bool})


def test_sensitivity_ranks_the_parameter_that_drives_the_metric():
    spec = load_spec(SPEC)
    sens = sensitivity(_table(spec), ["load.m", "load.B"], ["RISE-TAS"], ["tracking_Me"])
    assert [r["parameter"] for r in sens] == ["load.m", "load.B"]
    assert sens[0]["rho"] == pytest.approx(1.0) and abs(sens[1]["rho"]) < 0.7
    assert sens[0]["n"] == 12 * 2 * 2 * 2


@pytest.mark.parametrize("broken", [(), ("PID-CC",)])
def test_report_of_several_scenarios_and_variants(broken):
    spec = load_spec(SPEC)
    table = _table(spec, broken)
    summary = summarize(table, spec.as_dict())
    doc = build_robustness_report(table, summary, spec.as_dict())
    figures = [b for b in doc.blocks if isinstance(b, Figure)]
    assert [f.name for f in figures] == ["distributions", "yield", "scatter_rise-nn-tas",
                                         "scatter_rise-tas", "scatter_pid-cc"]
    assert all(f.png.startswith(b"\x89PNG") for f in figures)
    groups = [b for b in doc.blocks if isinstance(b, Table)
              and b.header[:3] == ["scenario", "variant", "controller"]][0]
    assert len(groups.rows) == 2 * 2 * 3 * 2
    html, md = render_html(doc, "t"), render_markdown(doc, "figures")
    assert "9. Rank stability" in html and "figures/yield.png" in md
    if broken:
        assert "integration failed" in html
        assert summary["errors"] == 12 * 2 * 2 * 2
        # no sample has every controller completed: no ranking to judge
        assert summary["rank_stability"]["tracking"]["samples"] == 0
        assert summary["rank_stability"]["tracking"]["fraction"] is None
    else:
        assert summary["rank_stability"]["tracking"]["fraction"] == 1.0


def test_report_without_uncertain_parameters():
    data = {k: v for k, v in SPEC.items() if k not in ("uncertain", "scenarios", "variants")}
    data["campaign"] = dict(SPEC["campaign"], samples=1, controllers=["RISE-TAS"])
    spec = load_spec(data)
    rows = _table(load_spec(dict(SPEC, campaign=data["campaign"],
                                 scenarios={"baseline": {}}, variants={"paper": {}})))
    rows = rows.drop(columns=["load.m", "load.B"])
    summary = summarize(rows, spec.as_dict())
    doc = build_robustness_report(rows, summary, spec.as_dict())
    html = render_html(doc, "t")
    assert "No uncertain parameter" in html and "One controller only" in html


#: A centre-of-mass sweep with a fixed and an adaptive variant (RISE-TAS only adapts).
SWEEP = {
    "campaign": {"name": "sweep", "controllers": ["RISE-TAS", "RFC-TAS"], "cases": [1],
                 "samples": 6, "seed": 2},
    "uncertain": {"load.m": {"distribution": "uniform", "low": -0.1, "high": 0.1,
                             "relative": True}},
    "scenarios": {"minus10": {"com_error": {"fraction": -0.1}},
                  "exact": {"com_error": {"fraction": 0.0}},
                  "shipped": {},
                  "plus20": {"com_error": {"fraction": 0.2}}},
    "variants": {"paper": {}, "adaptive": {"allocation": "adaptive",
                                           "controllers": ["RISE-TAS"]}},
    "thresholds": {"sync_Me_mm": 2.0},
}


def _sweep_table(spec):
    """Sync M_e = 0.5 + 10 |fraction| mm with the fixed allocation, 0.4 mm with the
    adaptive one; RFC-TAS's tracking M_e above RISE-TAS's."""
    from erectctl.campaign.sampling import sample_values
    values = sample_values(spec)
    fraction = {"minus10": -0.1, "exact": 0.0, "shipped": 0.018, "plus20": 0.2}
    rows = []
    for i, task in enumerate(spec.tasks()):
        row = {"run": i, "sample": task.sample, "scenario": task.scenario,
               "variant": task.variant, "controller": task.controller, "case": task.case,
               "load.m": values[task.sample][0]}
        for name, kind in METRIC_COLUMNS:
            row[name] = {"float": np.nan, "bool": False, "str": "", "int": 10}[kind]
        row["sync_Me"] = (0.4 if task.variant == "adaptive"
                          else 0.5 + 10.0 * abs(fraction[task.scenario])) + 1e-3 * task.sample
        row["tracking_Me"] = (0.02 if task.controller == "RISE-TAS" else 0.2) + 1e-4 * i
        row["peak_pressure_MPa"] = 6.0
        row["wall_s"] = 0.5
        row["passed"] = row["sync_Me"] <= 2.0
        row["failed_checks"] = "" if row["passed"] else "sync_Me_mm"
        rows.append(row)
    return pd.DataFrame(rows, columns=columns(spec)).astype({"passed": bool,
                                                             "relief_open": bool})


def test_a_sweep_of_one_fault_size_is_found_and_tabled():
    from erectctl.reports.robustness import fault_sweeps, sweep_rows
    spec = load_spec(SWEEP)
    d = spec.as_dict()
    (sweep,) = fault_sweeps(d)
    assert (sweep["kind"], sweep["key"], sweep["fixed"]) == ("com_error", "fraction", {})
    assert sweep["points"] == [(-0.1, "minus10"), (0.0, "exact"), (0.2, "plus20")]
    assert sweep["others"] == ["shipped"]
    summary = summarize(_sweep_table(spec), d)
    rows = sweep_rows(summary, d, sweep)
    # three series (RISE-TAS and RFC-TAS fixed, RISE-TAS adaptive) x (3 sizes + shipped)
    assert len(rows) == 3 * 4
    assert {r["label"] for r in rows} == {"RISE-TAS (paper)", "RFC-TAS (paper)",
                                          "RISE-TAS (adaptive)"}
    fixed = [r for r in rows if r["label"] == "RISE-TAS (paper)" and r["size"] is not None]
    assert [r["size"] for r in fixed] == [-0.1, 0.0, 0.2]
    assert [r["sync"]["p50"] for r in fixed] == pytest.approx([1.5025, 0.5025, 2.5025])
    assert [r["yield"] for r in fixed] == [1.0, 1.0, 0.0]
    doc = build_robustness_report(_sweep_table(spec), summary, d)
    names = [b.name for b in doc.blocks if isinstance(b, Figure)]
    assert "sweep_com_error_fraction" in names
    md = render_markdown(doc, "figures")
    assert "5. Metrics against the size of a fault" in md and "com_error.fraction" in md
    # sizes that differ in another key of the fault, or too few sizes: no sweep
    few = {"name": "x", "scenarios": [
        {"name": "a", "faults": [{"kind": "pump", "cylinder": 1, "displacement": 0.8}]},
        {"name": "b", "faults": [{"kind": "pump", "cylinder": 2, "displacement": 0.5}]},
        {"name": "c", "faults": [{"kind": "pump", "cylinder": 2, "displacement": 0.7}]}]}
    assert fault_sweeps(few) == []


def test_summary_and_ranks_of_a_variant_with_fewer_controllers():
    spec = load_spec(SWEEP)
    summary = summarize(_sweep_table(spec), spec.as_dict())
    keys = {(g["variant"], g["controller"]) for g in summary["groups"]}
    assert keys == {("paper", "RISE-TAS"), ("paper", "RFC-TAS"), ("adaptive", "RISE-TAS")}
    assert len(summary["groups"]) == 4 * 3
    rs = summary["rank_stability"]["tracking"]
    # the adaptive variant runs one controller: no ranking of its own, not in the totals
    assert {g["variant"] for g in rs["groups"]} == {"paper"}
    assert [v["variant"] for v in rs["variants"]] == ["paper"]
    assert rs["samples"] == 6 * 4 and rs["fraction"] == 1.0
    assert rs["order"] == ["RISE-TAS", "RFC-TAS"]


def _campaign_folder(path, spec, table):
    from erectctl.campaign.run import write_report
    d = dict(spec.as_dict(), fingerprint=spec.fingerprint())
    summary = summarize(table, d)
    path.mkdir(parents=True)
    _write_manifest(path, spec, d["fingerprint"])
    (path / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    table.to_parquet(path / "results.parquet")
    write_report(table, summary, d, path)
    return summary


def _write_manifest(path, spec, fingerprint):
    """campaign.json of the campaign folder ``path``, naming ``fingerprint``."""
    manifest = {"format": 1, "name": spec.name, "fingerprint": fingerprint,
                "spec": spec.as_dict()}
    (path / "campaign.json").write_text(json.dumps(manifest), encoding="utf-8")


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory):
    """The campaign folder of SWEEP with its report, written once; tests use copies."""
    path = tmp_path_factory.mktemp("sweep") / "sweep"
    spec = load_spec(SWEEP)
    _campaign_folder(path, spec, _sweep_table(spec))
    return path


def test_the_overview_is_computed_from_the_campaign_folders(sweep_folder, tmp_path, capsys):
    from erectctl import cli
    from erectctl.reports.overview import write_overview
    shutil.copytree(sweep_folder, tmp_path / "campaigns" / "sweep")
    other = load_spec(SPEC)
    _campaign_folder(tmp_path / "campaigns" / "made_up", other, _table(other))
    out = tmp_path / "robustness.md"
    write_overview([tmp_path / "campaigns" / "sweep", tmp_path / "campaigns" / "made_up"], out)
    text = out.read_text(encoding="utf-8")
    assert text.startswith("# Robustness of the paper's controllers")
    assert "## What a designer should conclude" in text
    # the fixed-against-adaptive statement follows the numbers
    assert ("RISE-TAS (case 1), `adaptive` against `paper` over com_error.fraction = -0.1, "
            "0, 0.2: the median sync M_e of `adaptive` is below `paper`'s at every one of the "
            "3 sizes") in text
    assert "within the 2 mm threshold at com_error.fraction = -0.1, 0, 0.2 (`adaptive`) " \
           "and -0.1, 0 (`paper`)" in text
    assert "RISE-TAS (adaptive) sync p50 / p95 [mm]" in text
    # links to each campaign's report and figures, relative to the overview
    assert "(campaigns/sweep/report.md)" in text
    assert "(campaigns/sweep/figures/sweep_com_error_fraction.png)" in text
    assert (tmp_path / "campaigns/sweep/figures/sweep_com_error_fraction.png").is_file()
    assert "The paper's tracking order (RISE-TAS < RFC-TAS) holds in every sample (100.0 % " \
           "of 24)" in text
    assert "### Across the campaigns" in text
    assert "RISE-TAS ends no run with a fatal warning." in text
    assert "## 2. `made_up`" in text and "scenario" in text
    # the command line writes the same file; a folder without a campaign is refused
    again = tmp_path / "again.md"
    assert cli.main(["campaign-overview", str(tmp_path / "campaigns" / "sweep"),
                     str(tmp_path / "campaigns" / "made_up"), "--out", str(again)]) == 0
    assert again.read_text(encoding="utf-8").replace(str(again), str(out)) == text
    capsys.readouterr()
    assert cli.main(["campaign-overview", str(tmp_path), "--out", str(again)]) == 2
    assert "no campaign.json" in capsys.readouterr().err


def test_the_overview_refuses_a_stale_summary(sweep_folder, tmp_path):
    from erectctl import ParameterError
    from erectctl.reports.overview import write_overview
    shutil.copytree(sweep_folder, tmp_path / "c")
    _write_manifest(tmp_path / "c", load_spec(SWEEP), "0" * 64)   # not the summary's
    with pytest.raises(ParameterError, match="another fingerprint"):
        write_overview([tmp_path / "c"], tmp_path / "o.md")
    assert not (tmp_path / "o.md").exists()
