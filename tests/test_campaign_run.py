"""A small campaign end to end (erectctl.campaign.run): the local pool and a Dask
LocalCluster give the same table and summary bit for bit, a run that fails is recorded,
an interrupted campaign resumes without recomputing a finished row, summary.json has
its schema, and report.html renders in headless Chromium.

8 samples x 2 controllers on case 1, cut at 2 s of the erection (about 0.03 s per run);
most of the time goes to starting the worker processes.
"""

import json
import math
import re

import numpy as np
import pandas as pd
import pytest

import erectctl
from erectctl import ParameterError, cli
from erectctl.campaign import load_spec, run
from erectctl.campaign.sampling import sample_parameters, sample_values
from erectctl.campaign.store import CHUNK_DIR, MANIFEST, RESULTS
from erectctl.campaign.summary import STATS

SPEC = {
    "campaign": {"name": "small", "controllers": ["RISE-TAS", "PID-CC"], "cases": [1],
                 "samples": 8, "seed": 0, "t_final": 2.0, "chunk": 2},
    # J below m L8^2 = 1.936e5 kg m^2 is no plant: sample 1 of seed 0 is one (an error row)
    "uncertain": {"load.J": {"distribution": "uniform", "low": 1.85e5, "high": 2.9e5},
                  "load.B": {"distribution": "normal", "sd": 0.1, "relative": True}},
    "thresholds": {"tracking_Me_deg": 0.5, "sync_Me_mm": 2.0, "relief_open": False},
}
N_RUNS = 16
TIMING = ["wall_s"]


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    return run(SPEC, tmp_path_factory.mktemp("local"), workers=2, progress=False)


@pytest.fixture(scope="module")
def dask_run(tmp_path_factory):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as cluster:
        with distributed.Client(cluster) as client:
            return run(SPEC, tmp_path_factory.mktemp("dask"), scheduler=client,
                       progress=False, report=False)


def test_the_table_has_one_row_per_run(local):
    t = local.table
    assert len(t) == N_RUNS and local.computed == N_RUNS
    assert list(t["run"]) == list(range(N_RUNS))
    spec = load_spec(SPEC)
    keys = [(task.sample, task.controller, task.case) for task in spec.tasks()]
    assert list(zip(t["sample"], t["controller"], t["case"])) == keys
    np.testing.assert_array_equal(t[["load.J", "load.B"]].to_numpy()[::2], sample_values(spec))
    assert (local.out / RESULTS).is_file() and not (local.out / CHUNK_DIR).exists()
    on_disk = pd.read_parquet(local.out / RESULTS)
    pd.testing.assert_frame_equal(on_disk, t)


def test_a_failed_run_is_recorded_not_raised(local):
    t = local.table
    bad = t[t["error"] != ""]
    assert set(bad["sample"]) == {1}
    assert all("parallel-axis" in e and e.startswith("ParameterError") for e in bad["error"])
    assert not bad["passed"].any() and set(bad["failed_checks"]) == {"error"}
    assert bad["tracking_Me"].isna().all()
    good = t[t["error"] == ""]
    assert good["tracking_Me"].notna().all() and (good["wall_s"] > 0).all()
    # the verdicts follow the thresholds
    expect = ((good["tracking_Me"] <= 0.5) & (good["sync_Me"] <= 2.0) & ~good["relief_open"]
              & good["ok"])
    assert (good["passed"] == expect).all()


def test_a_row_is_the_simulate_call(local):
    spec = load_spec(SPEC)
    row = local.table.iloc[4]
    params = sample_parameters(spec.base, spec.parameter_names, [row["load.J"], row["load.B"]])
    res = erectctl.simulate(row["controller"], int(row["case"]), params=params,
                            nominal=erectctl.nominal_parameters(), t_final=2.0)
    assert row["tracking_Me"] == res.tracking.Me and row["sync_Me"] == res.sync.Me
    assert row["tracking_sigma"] == res.tracking.sigma and row["n_rhs"] == res.n_rhs
    peak = max(res.signals[s].max() for s in ("P_Z1", "P_F1", "P_Z2", "P_F2"))
    assert row["peak_pressure_MPa"] == peak * 1e-6
    assert row["ok"] == res.ok
    assert row["relief_open"] == any(w.kind == "relief_open" for w in res.warnings)
    assert row["warnings"] == ";".join(sorted({w.kind for w in res.warnings}))


@pytest.mark.dask_client
def test_local_pool_and_dask_cluster_give_identical_results(local, dask_run):
    assert dask_run.executor.startswith("Dask cluster")
    pd.testing.assert_frame_equal(local.table.drop(columns=TIMING),
                                  dask_run.table.drop(columns=TIMING), check_exact=True)
    assert ((local.out / "summary.json").read_bytes()
            == (dask_run.out / "summary.json").read_bytes())


def test_summary_schema(local):
    s = json.loads((local.out / "summary.json").read_text(encoding="utf-8"))
    assert s == local.summary
    assert s["runs"] == N_RUNS and s["errors"] == 2
    assert s["failures"] == N_RUNS - int(local.table["passed"].sum())
    assert [(g["controller"], g["case"]) for g in s["groups"]] == [("RISE-TAS", 1),
                                                                  ("PID-CC", 1)]
    for g in s["groups"]:
        assert {"controller", "case", "scenario", "variant", "count", "failures", "errors",
                "yield", "tracking", "sync", "peak_pressure_MPa"} <= set(g)
        assert g["count"] == 8 and g["errors"] == 1
        assert g["yield"] == (g["count"] - g["failures"]) / g["count"]
        for kind in ("tracking", "sync"):
            for m in ("Me", "mu", "sigma"):
                st = g[kind][m]
                assert tuple(st) == STATS and st["p5"] <= st["p50"] <= st["p95"] <= st["max"]
        sub = local.table[(local.table["controller"] == g["controller"])
                          & (local.table["error"] == "")]
        assert g["tracking"]["Me"]["max"] == sub["tracking_Me"].max()
        assert g["tracking"]["Me"]["p50"] == pytest.approx(sub["tracking_Me"].median())
    rs = s["rank_stability"]
    assert rs["tracking"]["order"] == ["RISE-TAS", "PID-CC"]
    assert rs["tracking"]["samples"] == 7                  # sample 1 has no runs
    assert 0.0 <= rs["tracking"]["fraction"] <= 1.0
    assert "NaN" not in (local.out / "summary.json").read_text(encoding="utf-8")


def test_kill_and_resume(local, tmp_path):
    out = tmp_path / "killed"
    seen = []

    def stop_after_three(chunk_id, rows):
        seen.append(chunk_id)
        if len(seen) == 3:
            raise KeyboardInterrupt        # as a Ctrl-C or a killed parent would

    with pytest.raises(KeyboardInterrupt):
        run(SPEC, out, workers=2, progress=False, report=False, on_chunk=stop_after_three)
    chunks = sorted((out / CHUNK_DIR).glob("chunk-*.parquet"))
    assert len(chunks) == 3 and not (out / RESULTS).exists()
    before = pd.concat([pd.read_parquet(p) for p in chunks])
    assert not list(out.rglob("*.tmp"))
    res = run(SPEC, out, workers=2, progress=False, report=False, resume=True)
    assert res.computed == N_RUNS - len(before)
    # the rows of the finished chunks were read back, not recomputed: same wall times
    kept = res.table.set_index("run").loc[before["run"]]
    np.testing.assert_array_equal(kept["wall_s"].to_numpy(), before["wall_s"].to_numpy())
    pd.testing.assert_frame_equal(res.table.drop(columns=TIMING),
                                  local.table.drop(columns=TIMING), check_exact=True)
    assert (out / "summary.json").read_bytes() == (local.out / "summary.json").read_bytes()
    again = run(SPEC, out, workers=2, progress=False, report=False, resume=True)
    assert again.computed == 0
    pd.testing.assert_frame_equal(again.table, res.table)


def test_resume_refuses_another_campaign(local, tmp_path):
    other = json.loads(json.dumps(SPEC))
    other["campaign"]["seed"] = 1
    with pytest.raises(ParameterError, match="holds another campaign"):
        run(other, local.out, resume=True, progress=False)
    manifest = json.loads((local.out / MANIFEST).read_text(encoding="utf-8"))
    assert manifest["fingerprint"] == load_spec(SPEC).fingerprint()


def test_report_sections(local):
    html = (local.out / "report.html").read_text(encoding="utf-8")
    for heading in ("1. The campaign", "2. Yield and metrics", "3. Distributions",
                    "4. Yield per scenario", "5. Metrics against the size of a fault",
                    "6. Sensitivity", "7. Worst runs", "8. Stability conditions",
                    "9. Rank stability"):
        assert heading in html
    assert "parallel-axis" in html                     # the errors are listed
    assert "Lambda" in html and "kappa_min" in html
    md = (local.out / "report.md").read_text(encoding="utf-8")
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md):
        assert (local.out / link).is_file(), link
    srcs = re.findall(r'<img\b[^>]*?\bsrc="([^"]*)"', html)
    assert len(srcs) == 4 and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert not re.search(r"<(link|script)\b", html, re.IGNORECASE)


def test_report_renders_in_headless_chromium(local, tmp_path):
    from test_freqreport import _CHECK_SCRIPT, _chromium, _run_chromium
    exe = _chromium()
    page = tmp_path / "checked.html"
    text = (local.out / "report.html").read_text(encoding="utf-8")
    page.write_text(text.replace("</body>", _CHECK_SCRIPT + "\n</body>"), encoding="utf-8")
    dom = _run_chromium(exe, "--virtual-time-budget=5000", "--dump-dom", page.as_uri())
    match = re.search(r'<div id="imgcheck">(\d+)/(\d+)</div>', dom.stdout)
    assert match, f"no image check in the DOM (rc {dom.returncode}): {dom.stderr[-500:]}"
    assert int(match.group(1)) == int(match.group(2)) == 4


def test_cli_runs_a_campaign_and_prints_json(tmp_path, capsys):
    spec = tmp_path / "one.toml"
    spec.write_text('[campaign]\ncontrollers = ["RISE-TAS"]\ncases = [1]\nsamples = 1\n'
                    'seed = 2\nt_final = 0.5\n', encoding="utf-8")
    out = tmp_path / "out"
    status = cli.main(["campaign", str(spec), "--out", str(out), "--workers", "1", "--json",
                       "--no-progress"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    data = json.loads(captured.out)
    assert data["runs"] == 1 and data["computed"] == 1 and data["out"] == str(out)
    assert data["groups"][0]["yield"] == 1.0 and data["rank_stability"] is None
    assert math.isfinite(data["wall_s"]) and (out / "report.html").is_file()


def test_sensor_faults_run_on_the_sampled_engine(tmp_path):
    """The sensor faults reach erectctl.simulate(..., sample_time, sensors): noise changes
    the run and differs between samples, a bias shows in the tracking error (the loop
    regulates the biased reading, so the true error settles at the bias)."""
    spec = {"campaign": {"controllers": ["RISE-TAS"], "cases": [1], "samples": 2, "seed": 3,
                         "t_final": 2.0},
            "scenarios": {"ideal": {}, "noise": {"pressure_noise": {"sd": 0.05e6}},
                          "bias": {"theta_bias": {"bias": 1.7e-3}}}}
    res = run(spec, tmp_path / "sensors", workers=1, progress=False, report=False)
    t = res.table.set_index(["sample", "scenario"])
    assert (t["error"] == "").all()
    assert load_spec(spec).sample_time == 1e-3
    ideal, noise, bias = (t.xs(s, level="scenario")["tracking_Me"] for s in
                          ("ideal", "noise", "bias"))
    assert ideal[0] == ideal[1]                       # no noise: both samples alike
    assert noise[0] != ideal[0] and noise[0] != noise[1]
    bias_deg = math.degrees(1.7e-3)
    assert ideal[0] < 0.5 * bias_deg
    assert bias[0] > 0.95 * bias_deg                  # the error reaches the bias


def test_gain_files_reach_the_runs_of_a_campaign_and_its_variants(tmp_path, capsys):
    """campaign.gains, a variant's own gains and --gains: each row is the simulate call
    with those gains, lambda_min is that of the run's gains, and the fingerprint knows."""
    from erectctl import GainSet, Gains, PIDGains
    GainSet(pid=PIDGains(kP=20.0), rise=Gains(k1=10.0)).to_toml(tmp_path / "soft.toml")
    GainSet(pid=PIDGains(kP=60.0)).to_toml(tmp_path / "stiff.toml")
    spec_path = tmp_path / "g.toml"
    spec_path.write_text(
        '[campaign]\ncontrollers = ["RISE-TAS", "PID-CC"]\ncases = [1]\nsamples = 1\n'
        'seed = 4\nt_final = 1.0\ngains = "soft.toml"\n\n[variants.campaign]\n\n'
        '[variants.stiff]\ngains = "stiff.toml"\n', encoding="utf-8")
    spec = load_spec(spec_path)
    assert spec.gains.pid.kP == 20.0 and spec.variant("stiff").gains.pid.kP == 60.0
    res = run(spec, tmp_path / "out", workers=1, progress=False, report=False)
    t = res.table.set_index(["variant", "controller"])
    for variant, kP in (("campaign", 20.0), ("stiff", 60.0)):
        ours = erectctl.simulate("PID-CC", 1, gains=PIDGains(kP=kP), t_final=1.0)
        assert t.loc[(variant, "PID-CC"), "tracking_Me"] == pytest.approx(ours.tracking.Me,
                                                                          rel=1e-9)
    g = Gains()
    kappa = erectctl.lyapunov_matrix(k1=10.0, k2=g.k2, k3=g.k3, k4=g.k4, kr=g.k_r).kappa_min
    assert t.loc[("campaign", "RISE-TAS"), "lambda_min"] == pytest.approx(kappa)
    paper = erectctl.lyapunov_matrix(k1=g.k1, k2=g.k2, k3=g.k3, k4=g.k4, kr=g.k_r).kappa_min
    assert t.loc[("stiff", "RISE-TAS"), "lambda_min"] == pytest.approx(paper)
    assert spec.with_gains(None).fingerprint() != spec.fingerprint()
    # --gains replaces the campaign's gains (the variant keeps its own)
    status = cli.main(["campaign", str(spec_path), "--out", str(tmp_path / "cli"),
                       "--workers", "1", "--json", "--no-progress",
                       "--gains", str(tmp_path / "stiff.toml")])
    assert status == 0, capsys.readouterr().err
    table = pd.read_parquet(tmp_path / "cli" / "results.parquet").set_index(
        ["variant", "controller"])
    assert table.loc[("campaign", "PID-CC"), "tracking_Me"] == pytest.approx(
        t.loc[("stiff", "PID-CC"), "tracking_Me"], rel=1e-9)


def test_a_variant_with_fewer_controllers_runs_them_only_and_resumes(tmp_path):
    """[variants.adaptive] controllers = ["RISE-TAS"]: its rows are RISE-TAS's only, the
    summary has no group (nor ranking) for the controllers it leaves out, and an
    interrupted campaign resumes to the same table."""
    spec = {"campaign": {"name": "subset", "controllers": ["RISE-TAS", "RFC-TAS"],
                         "cases": [1], "samples": 2, "seed": 1, "t_final": 1.0, "chunk": 2},
            "scenarios": {"minus10": {"com_error": {"fraction": -0.1}},
                          "exact": {"com_error": {"fraction": 0.0}},
                          "plus10": {"com_error": {"fraction": 0.1}}},
            "variants": {"paper": {}, "adaptive": {"allocation": "adaptive",
                                                   "controllers": ["RISE-TAS"]}}}
    n = 2 * 3 * (2 + 1)
    assert load_spec(spec).n_runs == n
    out = tmp_path / "subset"

    def stop(chunk_id, rows):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run(spec, out, workers=1, progress=False, report=False, on_chunk=stop)
    res = run(spec, out, workers=1, progress=False, resume=True)
    assert res.computed == n - 2 and len(res.table) == n
    t = res.table
    assert set(t[t["variant"] == "adaptive"]["controller"]) == {"RISE-TAS"}
    assert (t["error"] == "").all()
    paper = t[(t["variant"] == "paper") & (t["controller"] == "RISE-TAS")]
    adaptive = t[t["variant"] == "adaptive"]
    assert not np.array_equal(paper["sync_Me"].to_numpy(), adaptive["sync_Me"].to_numpy())
    s = res.summary
    assert {(g["variant"], g["controller"]) for g in s["groups"]} == {
        ("paper", "RISE-TAS"), ("paper", "RFC-TAS"), ("adaptive", "RISE-TAS")}
    rs = s["rank_stability"]["sync"]
    assert {g["variant"] for g in rs["groups"]} == {"paper"} and rs["samples"] == 2 * 3
    fresh = run(spec, tmp_path / "fresh", workers=1, progress=False, report=False)
    pd.testing.assert_frame_equal(res.table.drop(columns=TIMING),
                                  fresh.table.drop(columns=TIMING), check_exact=True)
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "figures/sweep_com_error_fraction.png" in md and "RISE-TAS (adaptive)" in md
