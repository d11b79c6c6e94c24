"""The overview of several robustness campaigns: ``reports/robustness.md``.

:func:`write_overview` (``erectctl campaign-overview``) builds it from the
campaign folders' ``campaign.json``, ``summary.json`` and ``results.parquet``
(:func:`load_campaign`, :func:`build_overview`): per campaign its set-up,
yields, percentiles, rank stability and swept fault, and a list of what a
designer should conclude, each statement computed from those numbers.

Layer: reports.  Imports :mod:`erectctl.reports.robustness` (the campaign
report's helpers), the paper's tables and the base layer (errors, atomic
writes); never the campaign layer.
"""

import math

import numpy as np

from .document import Document
from .format import format_optional as _g
from .format import percent as _pct
from .robustness import (METRICS, completed_runs, distribution_text, fault_sweeps, sensitivity,
                         series, sweep_rows, sweep_title, variant_controllers)

__all__ = ["load_campaign", "pairwise_inversions", "build_overview", "write_overview",
           "OVERVIEW_FILES"]


#: Files of a campaign folder that the overview needs (``results.parquet`` is
#: read when present: the pairwise ranks, the beta check, the compute time).
OVERVIEW_FILES = ("campaign.json", "summary.json")


def load_campaign(folder):
    """The spec, summary and results of the campaign folder ``folder``.

    Parameters
    ----------
    folder : path-like
        A folder written by ``erectctl campaign`` (``campaign.json``,
        ``summary.json``, optionally ``results.parquet`` and ``figures/``).

    Returns
    -------
    dict
        ``{"folder", "name", "spec", "summary", "table", "figures"}``:
        ``table`` is the results :class:`pandas.DataFrame` or None,
        ``figures`` the names of the PNG files in ``figures/``.

    Raises
    ------
    ParameterError
        A file is missing or unreadable, or the summary is not that of the
        folder's campaign (another fingerprint: a stale summary).
    """
    import json
    import pathlib

    from ..errors import ParameterError
    folder = pathlib.Path(folder)
    data = {}
    for name in OVERVIEW_FILES:
        path = folder / name
        if not path.is_file():
            raise ParameterError(f"campaign folder {folder}: no {name} (run erectctl campaign "
                                 f"SPEC.toml --out {folder} first)")
        try:
            data[name] = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ParameterError(f"campaign folder {folder}: {name} unreadable ({exc})") \
                from None
    manifest, summary = data["campaign.json"], data["summary.json"]
    if summary.get("fingerprint") != manifest.get("fingerprint"):
        raise ParameterError(f"campaign folder {folder}: summary.json is not that of its "
                             f"campaign.json (another fingerprint); run erectctl campaign "
                             f"SPEC.toml --out {folder} --resume to rewrite it")
    table = None
    if (folder / "results.parquet").is_file():
        import pandas as pd
        table = pd.read_parquet(folder / "results.parquet")
    figures = sorted(p.name for p in (folder / "figures").glob("*.png"))
    return {"folder": folder, "name": manifest.get("name", folder.name),
            "spec": manifest["spec"], "summary": summary, "table": table,
            "figures": figures}


def _groups_of(summary):
    return {(g["scenario"], g["variant"], g["controller"], g["case"]): g
            for g in summary["groups"]}


def _st(group, kind, stat):
    """A percentile of a group's M_e (None when no run completed)."""
    st = group[kind]["Me"] if kind in ("tracking", "sync") else group[kind]
    return None if st is None else st[stat]


def _three(st, digits=3):
    return "-" if st is None else (f"{_g(st['p50'], digits)} / {_g(st['p95'], digits)} / "
                                   f"{_g(st['max'], digits)}")


def _checks_text(group, top=3):
    """The thresholds (or fatal warnings) that runs of ``group`` failed, most first, with
    their counts ("" when none)."""
    checks = sorted(group["failed_checks"].items(), key=lambda kv: (-kv[1], kv[0]))
    return ", ".join(f"{k} {n}" for k, n in checks[:top])


def pairwise_inversions(table, summary):
    """How often each adjacent pair of the paper's order is inverted.

    Parameters
    ----------
    table : pandas.DataFrame
        The results table.
    summary : dict
        The content of ``summary.json`` (its rank-stability groups give each
        group's order).

    Returns
    -------
    dict
        ``{kind: [{"better", "worse", "samples", "inverted", "fraction",
        "median_better", "median_worse"}]}`` for kind in tracking, sync:
        ``better`` comes first in the paper's order; ``inverted`` counts the
        samples where its M_e is not below ``worse``'s, over every group that
        ranks both (the groups of the variants that run every controller,
        as the summary's totals); the medians are of the two controllers' M_e
        over those samples.
    """
    rs = summary.get("rank_stability") or {}
    done = completed_runs(table)
    out = {}
    for kind in ("tracking", "sync"):
        counts, values = {}, {}
        top = set((rs.get(kind) or {}).get("order", []))
        for g in (rs.get(kind) or {}).get("groups", []):
            if set(g["order"]) != top:        # a variant with fewer controllers
                continue
            sub = done[(done["case"] == g["case"]) & (done["scenario"] == g["scenario"])
                       & (done["variant"] == g["variant"])]
            wide = sub.pivot_table(index="sample", columns="controller",
                                   values=f"{kind}_Me", aggfunc="first")
            for a, b in zip(g["order"], g["order"][1:]):
                if a not in wide or b not in wide:
                    continue
                pair = wide[[a, b]].dropna().to_numpy()
                values.setdefault((a, b), []).append(pair)
                n, inv = counts.get((a, b), (0, 0))
                counts[(a, b)] = (n + len(pair), inv + int(np.count_nonzero(pair[:, 0]
                                                                            >= pair[:, 1])))
        out[kind] = []
        for (a, b), (n, inv) in counts.items():
            both = np.concatenate(values[(a, b)]) if n else np.zeros((0, 2))
            out[kind].append({"better": a, "worse": b, "samples": n, "inverted": inv,
                              "fraction": inv / n if n else None,
                              "median_better": float(np.median(both[:, 0])) if n else None,
                              "median_worse": float(np.median(both[:, 1])) if n else None})
    return out


def _size_text(sizes):
    return ", ".join(_g(x, 3) for x in sizes) if sizes else "none"


def _compare_variants(rows, threshold):
    """Per controller with two variants or more: the reference variant (its first)
    against each other one, over the sizes both have (sync and tracking p50)."""
    out = []
    by = {}
    for r in rows:
        if r["size"] is not None:
            by.setdefault((r["controller"], r["case"]), {}).setdefault(r["variant"], {})[
                r["size"]] = r
    for (c, case), variants in by.items():
        names = list(variants)
        for other in names[1:]:
            ref = variants[names[0]]
            sizes = sorted(set(ref) & set(variants[other]))
            pairs = [(x, ref[x], variants[other][x]) for x in sizes
                     if ref[x]["sync"] is not None and variants[other][x]["sync"] is not None]
            if not pairs:
                continue
            out.append({"controller": c, "case": case, "reference": names[0],
                        "variant": other, "pairs": pairs, "threshold": threshold})
    return out


def _comparison_statements(comp, title):
    c, ref, var = comp["controller"], comp["reference"], comp["variant"]
    pairs = comp["pairs"]
    ratios = [b["sync"]["p50"] / a["sync"]["p50"] for _x, a, b in pairs if a["sync"]["p50"] > 0]
    lower = [x for x, a, b in pairs if b["sync"]["p50"] < a["sync"]["p50"]]
    n = len(pairs)
    if len(lower) == n:
        where = f"below `{ref}`'s at every one of the {n} sizes"
    elif not lower:
        where = f"not below `{ref}`'s at any of the {n} sizes"
    else:
        where = f"below `{ref}`'s at {len(lower)} of the {n} sizes ({_size_text(lower)})"
    ref_span = [a["sync"]["p50"] for _x, a, _b in pairs]
    var_span = [b["sync"]["p50"] for _x, _a, b in pairs]
    text = (f"{c} (case {comp['case']}), `{var}` against `{ref}` over {title} = "
            f"{_size_text([x for x, _a, _b in pairs])}: the median sync M_e of `{var}` is "
            f"{where}" + (f" (ratio {_g(min(ratios), 2)} to {_g(max(ratios), 2)})"
                          if ratios else "")
            + f"; it spans {_g(min(var_span))} to {_g(max(var_span))} mm against "
              f"{_g(min(ref_span))} to {_g(max(ref_span))} mm.")
    th = comp["threshold"]
    if th is not None:
        def within(side):
            return [x for x, a, b in pairs
                    if (a, b)[side]["sync"]["p95"] is not None
                    and (a, b)[side]["sync"]["p95"] <= th]
        text += (f"  Sync M_e p95 within the {_g(th)} mm threshold at {title} = "
                 f"{_size_text(within(1))} (`{var}`) and {_size_text(within(0))} (`{ref}`).")
    tr = [b["tracking"]["p50"] / a["tracking"]["p50"] for _x, a, b in pairs
          if a["tracking"] is not None and b["tracking"] is not None and a["tracking"]["p50"] > 0]
    if tr:
        if all(0.9 <= r <= 1.1 for r in tr):
            text += f"  Its median tracking M_e stays within 10 % of `{ref}`'s."
        else:
            text += (f"  Its median tracking M_e is {_g(min(tr), 2)} to {_g(max(tr), 2)} times "
                     f"`{ref}`'s.")
    return text


def _order_statement(camp, kind, rs, inversions):
    entry = rs[kind]
    label = {"tracking": "tracking", "sync": "synchronisation"}[kind]
    f = entry["fraction"]
    if f is None:
        return None
    if f == 1.0:
        verdict = "holds in every sample"
    elif f >= 0.95:
        verdict = "holds in nearly every sample"
    elif f >= 0.5:
        verdict = "holds in a majority of the samples, not in all"
    else:
        verdict = "does not hold in most samples: the model does not reproduce the paper's " \
                  "ranking here"
    text = (f"`{camp['name']}`: the paper's {label} order ({' < '.join(entry['order'])}) "
            f"{verdict} ({_pct(f)} of {entry['samples']}).")
    pairs = sorted((p for p in inversions.get(kind, []) if p["fraction"]),
                   key=lambda p: -p["fraction"])
    if pairs and f < 1.0:
        text += "  Out of order: " + "; ".join(
            f"{p['worse']} at or below {p['better']} in {_pct(p['fraction'])} of "
            f"{p['samples']} samples (medians {p['worse']} {_g(p['median_worse'])}, "
            f"{p['better']} {_g(p['median_better'])} {'deg' if kind == 'tracking' else 'mm'})"
            for p in pairs) + "."
    return text


def _reference_statement(camp, groups, ref, describe):
    """The yields of the reference scenario (the first), every series and case."""
    spec = camp["spec"]
    cells = []
    for c, v, label in series(spec):
        for case in spec["cases"]:
            g = groups.get((ref, v, c, case))
            if g is not None:
                why = _checks_text(g)
                cells.append(f"{label} {_pct(g['yield'])}" + (f" (failed: {why})" if why
                                                               else ""))
    return (f"`{camp['name']}` / `{ref}` ({describe[ref]}), the reference below: yield "
            + "; ".join(cells) + ".")


def _yield_changes(spec, groups, s, ref):
    """(changes of yield against ``ref`` in words, whether no run of ``s`` passes)."""
    changes, none_pass = [], True
    for c, v, label in series(spec):
        for case in spec["cases"]:
            g, g0 = groups.get((s, v, c, case)), groups.get((ref, v, c, case))
            if g is None or g0 is None:
                continue
            if g["yield"]:
                none_pass = False
            if g["yield"] != g0["yield"]:
                why = _checks_text(g, top=5)
                changes.append(f"{label} {_pct(g0['yield'])} -> {_pct(g['yield'])}"
                               + (f" (failed: {why})" if why else ""))
    return changes, none_pass


def _lowest_sync(spec, groups, key):
    """(median sync M_e [mm], label) of the series lowest in scenario ``key``, or None."""
    cand = [(g["sync"]["Me"]["p50"], label) for c, v, label in series(spec)
            for case in spec["cases"]
            for g in [groups.get((key, v, c, case))]
            if g is not None and g["sync"]["Me"] is not None]
    return min(cand) if cand else None


def _scenario_statement(camp, groups, s, ref, describe):
    """What scenario ``s`` changes against the reference scenario ``ref``."""
    spec = camp["spec"]
    changes, none_pass = _yield_changes(spec, groups, s, ref)
    head = f"`{camp['name']}` / `{s}` ({describe[s]}) against `{ref}`"
    if none_pass:
        text = f"{head}: no controller passes" + (f"; {'; '.join(changes)}."
                                                  if changes else ".")
    elif changes:
        text = f"{head}: yield {'; '.join(changes)}."
    else:
        text = f"{head}: every controller keeps its yield."
    best, best_ref = _lowest_sync(spec, groups, s), _lowest_sync(spec, groups, ref)
    if best and best_ref and best[1] != best_ref[1]:
        text += (f"  The lowest median sync M_e is {best[1]}'s ({_g(best[0])} mm), "
                 f"no longer {best_ref[1]}'s.")
    return text


def _scenario_statements(camp):
    """One statement per scenario whose yields differ from the first scenario's."""
    spec = camp["spec"]
    groups = _groups_of(camp["summary"])
    scen = [s["name"] for s in spec["scenarios"]]
    describe = {s["name"]: s["describe"] for s in spec["scenarios"]}
    ref = scen[0]
    return ([_reference_statement(camp, groups, ref, describe)]
            + [_scenario_statement(camp, groups, s, ref, describe) for s in scen[1:]])


def _single_scenario_statements(camp):
    spec, summary, table = camp["spec"], camp["summary"], camp["table"]
    groups = _groups_of(summary)
    s = spec["scenarios"][0]["name"]
    params = [u["name"] for u in spec["uncertain"]]
    out = []
    for c, v, label in series(spec):
        for case in spec["cases"]:
            g = groups.get((s, v, c, case))
            if g is None:
                continue
            if g["yield"] == 1.0:
                text = f"`{camp['name']}`: {label} passes in all {g['count']} runs"
            else:
                why = _checks_text(g, top=5) or "-"
                text = (f"`{camp['name']}`: {label} passes in {_pct(g['yield'])} of "
                        f"{g['count']} runs (failed checks: {why})")
            text += (f"; tracking M_e p50 / p95 / max {_three(g['tracking']['Me'])} deg, "
                     f"sync {_three(g['sync']['Me'])} mm")
            if g["relief_open"]:
                text += f"; relief valve open in {_pct(g['relief_open'])} of the runs"
            if table is not None and params and g["yield"] != 1.0:
                sub = table[(table["variant"] == v) & (table["case"] == case)]
                sens = [r for r in sensitivity(sub, params, [c], ("tracking_Me", "sync_Me"))
                        if math.isfinite(r["rho"]) and r["p"] < 0.05]
                if sens:
                    top = max(sens, key=lambda r: abs(r["rho"]))
                    text += (f"; its {METRICS[top['metric']][0]} follows `{top['parameter']}` "
                             f"(Spearman rho {_g(top['rho'], 2)})")
            out.append(text + ".")
    return out


def _paper_statements(camp):
    """The median M_e of the first scenario (when it has no fault) against the paper's
    Tables 2-5 (the nominal plant there, the samples here)."""
    from .runs import PAPER_TABLES
    spec, summary = camp["spec"], camp["summary"]
    first, variant = spec["scenarios"][0], spec["variants"][0]
    if first["faults"] or variant["kwargs"] or variant.get("gains"):
        return []
    groups = _groups_of(summary)
    out = []
    for case in spec["cases"]:
        for kind, unit in (("tracking", "deg"), ("sync", "mm")):
            paper = PAPER_TABLES.get((case, kind), {})
            cells = []
            for c in variant_controllers(spec)[variant["name"]]:
                g = groups.get((first["name"], variant["name"], c, case))
                med = None if g is None else _st(g, kind, "p50")
                if med is not None and c in paper and paper[c][0] > 0:
                    cells.append(f"{c} {_g(med)} against {_g(paper[c][0])} "
                                 f"({_g(med / paper[c][0], 2)}x)")
            if cells:
                out.append(f"`{camp['name']}` / `{first['name']}`, case {case}: median {kind} "
                           f"M_e [{unit}] over the samples against the paper's table (its "
                           f"nominal plant): " + "; ".join(cells) + ".")
    return out


def _headline(camp):
    """Per series: the yield over every run of the campaign, highest first."""
    spec, summary = camp["spec"], camp["summary"]
    totals = {}
    for g in summary["groups"]:
        label = next(lab for c, v, lab in series(spec)
                     if c == g["controller"] and v == g["variant"])
        n, passed = totals.get(label, (0, 0))
        totals[label] = (n + g["count"], passed + g["count"] - g["failures"])
    ranked = sorted(totals.items(), key=lambda kv: (-(kv[1][1] / kv[1][0]) if kv[1][0]
                                                    else 0.0, kv[0]))
    cells = "; ".join(f"{label} {_pct(p / n if n else None)}" for label, (n, p) in ranked)
    text = f"`{camp['name']}`: yield over all its runs: {cells}."
    if len(spec["scenarios"]) > 1:
        groups = _groups_of(summary)
        none = [s["name"] for s in spec["scenarios"]
                if not any(groups.get((s["name"], v, c, k), {}).get("yield")
                           for c, v, _lab in series(spec) for k in spec["cases"])]
        if none:
            text += (f"  No controller passes any run in {len(none)} of the "
                     f"{len(spec['scenarios'])} scenarios ({', '.join(none)}).")
        else:
            text += "  Some controller passes in every scenario."
    return text


def _beta_statements(camp):
    table = camp["table"]
    if table is None or "beta_required_smooth" not in table:
        return []
    beta = table[np.isfinite(table["beta_required_smooth"].to_numpy(float))]
    out = []
    for c in camp["spec"]["controllers"]:
        b = beta[beta["controller"] == c]
        if len(b):
            ok = float(np.mean(b["beta_satisfied_smooth"].to_numpy(float) > 0.5))
            req = b["beta_required_smooth"].to_numpy(float)
            whole = b["beta_required"].to_numpy(float)
            out.append(f"`{camp['name']}`: Eq. 53 with the paper's beta = 5 holds on the "
                       f"smooth part of the erection in {_pct(ok)} of {len(b)} samples for {c} "
                       f"(required beta median {_g(np.median(req), 2)}, at most "
                       f"{_g(req.max(), 2)} rad/s^3); over the whole run, impacts included, "
                       f"the median required is {_g(np.nanmedian(whole), 3)}.")
    return out


def _conclusions(campaigns):
    """[(campaign, [statement])]: each statement computed from the campaign's numbers."""
    return [(camp, _campaign_conclusions(camp)) for camp in campaigns]


def _campaign_conclusions(camp):
    """The statements of one campaign, each prefixed with the campaign's name."""
    spec, summary = camp["spec"], camp["summary"]
    out = [_headline(camp)]
    if len(spec["scenarios"]) == 1:
        out += _single_scenario_statements(camp)
    sweeps = fault_sweeps(spec)
    for sweep in sweeps:
        rows = sweep_rows(summary, spec, sweep)
        th = spec["thresholds"].get("sync_Me_mm")
        for comp in _compare_variants(rows, th):
            out.append(f"`{camp['name']}`: " + _comparison_statements(comp,
                                                                     sweep_title(sweep)))
    if len(spec["scenarios"]) > 1 and not sweeps:
        out += _scenario_statements(camp)
    rs = summary.get("rank_stability")
    if rs:
        inv = {} if camp["table"] is None else pairwise_inversions(camp["table"], summary)
        for kind in ("tracking", "sync"):
            text = _order_statement(camp, kind, rs, inv)
            if text:
                out.append(text)
    out += _paper_statements(camp)
    out += _beta_statements(camp)
    return out


def _across_statements(campaigns):
    """Per controller, over every campaign: the runs with a fatal warning (the failed
    checks that are no threshold nor an error) and the runs whose relief valve opened."""
    fatal, relief = {}, {}
    for camp in campaigns:
        th = set(camp["spec"]["thresholds"])
        for g in camp["summary"]["groups"]:
            c = g["controller"]
            for name, n in g["failed_checks"].items():
                if name not in th and name != "error":
                    fatal.setdefault(c, {}).setdefault(name, {}).setdefault(camp["name"], 0)
                    fatal[c][name][camp["name"]] += n
            done = g["count"] - g["errors"]
            if g["relief_open"] is not None and done:
                runs, opened = relief.get(c, (0, 0))
                relief[c] = (runs + done, opened + round(g["relief_open"] * done))
    out = []
    controllers = list(dict.fromkeys(c for camp in campaigns
                                     for c in camp["spec"]["controllers"]))
    for c in controllers:
        for name, where in sorted(fatal.get(c, {}).items()):
            total = sum(where.values())
            out.append(f"{c} ends {total} runs with the fatal warning `{name}` ("
                       + ", ".join(f"`{k}` {n}" for k, n in where.items()) + ").")
        if c not in fatal:
            out.append(f"{c} ends no run with a fatal warning.")
        runs, opened = relief.get(c, (0, 0))
        if runs:
            out.append(f"{c} opens a relief valve in {opened} of its {runs} completed runs "
                       f"({_pct(opened / runs)}).")
    return out


def _rel(path, base):
    import os
    return os.path.relpath(path, base).replace(os.sep, "/")


def _overview_setup(doc, camp, base):
    spec, summary = camp["spec"], camp["summary"]
    folder = _rel(camp["folder"], base)
    runs = variant_controllers(spec)
    variants = "; ".join(
        f"`{v['name']}`"
        + (f" ({', '.join(f'{k}={x!r}' for k, x in v['kwargs'].items())})" if v["kwargs"]
           else "")
        + (f" with {', '.join(runs[v['name']])}" if v.get("controllers") else "")
        for v in spec["variants"])
    unc = ", ".join(f"`{u['name']}` {distribution_text(u)}" for u in spec["uncertain"]) or "none"
    th = ", ".join(f"{k} {str(x).lower() if isinstance(x, bool) else _g(x, 4)}"
                   for k, x in spec["thresholds"].items()) or "none (a run passes when it "\
                                                              "completes)"
    text = (f"Report: [{folder}/report.md]({folder}/report.md) "
            f"([HTML]({folder}/report.html)).  Controllers {', '.join(spec['controllers'])} "
            f"on case(s) {', '.join(str(c) for c in spec['cases'])}; {spec['samples']} samples "
            f"(seed {spec['seed']}) x {len(spec['scenarios'])} scenario(s) x "
            f"{len(spec['variants'])} variant(s) ({variants}): **{summary['runs']} runs**, "
            f"{summary['failures']} failed, {summary['errors']} with an error.  "
            f"Controllers' model: {spec['nominal']}.  Uncertain: {unc}.  Thresholds: {th}.")
    if spec.get("sample_time") is not None:
        text += f"  Sampled controller, T = {_g(spec['sample_time'])} s."
    table = camp["table"]
    if table is not None and "wall_s" in table:
        text += (f"  The runs took {_g(float(np.nansum(table['wall_s'])) / 60.0, 2)} min of "
                 f"compute (sum of their wall times).")
    doc.p(text)
    if len(spec["scenarios"]) > 1:
        doc.p("Scenarios: " + "; ".join(f"`{s['name']}` {s['describe']}"
                                        for s in spec["scenarios"]) + ".")


def _overview_yields(doc, camp):
    spec, summary = camp["spec"], camp["summary"]
    groups = _groups_of(summary)
    ser = series(spec)
    cases = spec["cases"]
    if len(spec["scenarios"]) == 1:
        s = spec["scenarios"][0]["name"]
        rows = []
        for c, v, label in ser:
            for case in cases:
                g = groups.get((s, v, c, case))
                if g is None:
                    continue
                pp = g["peak_pressure_MPa"]
                rows.append((label, case, g["count"], _pct(g["yield"]),
                             _three(g["tracking"]["Me"]), _three(g["sync"]["Me"]),
                             "-" if pp is None else _g(pp["max"], 3),
                             _pct(g["relief_open"])))
        doc.table(("controller", "case", "runs", "yield", "tracking M_e p50 / p95 / max [deg]",
                   "sync M_e p50 / p95 / max [mm]", "peak pressure max [MPa]", "relief open"),
                  rows, caption="Yield and M_e percentiles (summary.json)")
        return
    head = ["scenario"] + [f"{label}" + (f", case {k}" if len(cases) > 1 else "")
                           for _c, _v, label in ser for k in cases]
    rows = []
    for sc in spec["scenarios"]:
        row = [sc["name"]]
        for c, v, _label in ser:
            for case in cases:
                g = groups.get((sc["name"], v, c, case))
                if g is None:
                    row.append("-")
                    continue
                row.append(f"{_pct(g['yield'])}; {_g(_st(g, 'sync', 'p50'))} mm; "
                           f"{_g(_st(g, 'tracking', 'p50'))} deg")
        rows.append(row)
    doc.table(head, rows, caption="Per scenario: yield; median sync M_e [mm]; median tracking "
                                  "M_e [deg] (summary.json)")


def _overview_rank(doc, camp):
    rs = camp["summary"].get("rank_stability")
    if not rs:
        doc.p("No ranking (one controller per variant).")
        return
    rows = []
    for kind in ("tracking", "sync"):
        e = rs[kind]
        rows.append((kind, "every controller", " < ".join(e["order"]), e["samples"], e["holds"],
                     _pct(e["fraction"])))
        variants = e.get("variants", [])
        if len(variants) > 1:
            rows += [(kind, f"variant {v['variant']}", " < ".join(v["order"]), v["samples"],
                      v["holds"], _pct(v["fraction"])) for v in variants]
    doc.table(("M_e", "over", "paper's order", "samples", "holds", "fraction"), rows,
              caption="Rank stability: samples in which the controllers' M_e are in the "
                      "paper's order (Tables 2-5)")


def _overview_sweeps(doc, camp, base):
    spec, summary = camp["spec"], camp["summary"]
    folder = _rel(camp["folder"], base)
    for n, sweep in enumerate(fault_sweeps(spec)):
        title = sweep_title(sweep)
        rows = sweep_rows(summary, spec, sweep)
        labels = list(dict.fromkeys(r["label"] for r in rows))
        sizes = [x for x, _name in sweep["points"]] + [None] * len(sweep["others"])
        names = [name for _x, name in sweep["points"]] + sweep["others"]
        by = {(r["label"], r["case"], r["scenario"]): r for r in rows}
        table = []
        for case in spec["cases"]:
            for size, name in zip(sizes, names):
                row = [case, "-" if size is None else _g(size, 3), name]
                for label in labels:
                    r = by.get((label, case, name))
                    row.append("-" if r is None or r["sync"] is None else
                               f"{_g(r['sync']['p50'])} / {_g(r['sync']['p95'])}")
                table.append(row)
        doc.table(["case", title, "scenario"] + [f"{label} sync p50 / p95 [mm]"
                                                 for label in labels], table,
                  caption=f"Sync M_e against {title}, one column per controller and variant")
        fig = f"sweep_{sweep['kind']}_{sweep['key']}" + (f"_{n}" if n else "") + ".png"
        if fig in camp["figures"]:
            doc.p(f"![sync and tracking M_e against {title}]({folder}/figures/{fig})")


def build_overview(campaigns, base=".", out="reports/robustness.md"):
    """The overview of several campaigns as a :class:`~erectctl.reports.document.Document`.

    Every number comes from the campaigns' ``summary.json`` and results
    tables; the statements of "What a designer should conclude" are
    computed from them (each worded on what its numbers show).

    Parameters
    ----------
    campaigns : sequence of dict
        Of :func:`load_campaign`, in the overview's order.
    base : path-like
        The folder the overview is written to (links are relative to it).
    out : str
        The overview's path as the regeneration command gives it.

    Returns
    -------
    Document
    """
    doc = Document()
    doc.h(1, "Robustness of the paper's controllers: the campaigns")
    names = [c["name"] for c in campaigns]
    folders = [_rel(c["folder"], base) for c in campaigns]
    doc.p("Generated by `erectctl campaign-overview` from the `summary.json` and "
          "`results.parquet` of the campaign folders " + ", ".join(f"`{f}`" for f in folders)
          + "; do not edit it by hand: every number and every statement below is computed "
            "from those files, and regenerating the campaigns and this page updates both.  "
            "M_e, mu, sigma are Eqs. 69-71 of the tracking error [deg] and the "
            "synchronisation error [mm] over the whole run.  The thresholds are a designer's "
            "choice, not the paper's (the paper reports no pass/fail limit); a run also "
            "fails on a fatal warning (load not lifted, end angle not reached, tracking lost, "
            "integrator stopped).  Where a statement says the model does not reproduce the "
            "paper, `reports/paper_comparison.md` (generated on the same plant) shows where "
            "and when the nominal runs differ from the paper's tables and figures.")
    shown = [_rel(c["folder"], ".") for c in campaigns]
    commands = "\n".join(f"erectctl campaign campaigns/{n}.toml --out {f} --workers 2"
                         for n, f in zip(names, shown))
    doc.p("Regenerate (the specs are `campaigns/<name>.toml`):\n\n```sh\n" + commands
          + f"\nerectctl campaign-overview {' '.join(shown)} --out {out}\n```")
    doc.h(2, "What a designer should conclude")
    doc.p("Per campaign, each statement computed from its summary and results (the "
          "percentiles are over the samples; the yield is the fraction of runs that pass).")
    for camp, statements in _conclusions(campaigns):
        doc.h(3, f"`{camp['name']}`")
        prefix = f"`{camp['name']}`"
        lines = []
        for text in statements:
            if text.startswith(prefix):
                text = text[len(prefix):].lstrip(":/ ")
            lines.append("* " + text[:1].upper() + text[1:])
        doc.p("\n".join(lines))
    if len(campaigns) > 1:
        doc.h(3, "Across the campaigns")
        doc.p("\n".join(f"* {text}" for text in _across_statements(campaigns)))
    for i, camp in enumerate(campaigns, start=1):
        doc.h(2, f"{i}. `{camp['name']}`: `{_rel(camp['folder'], base)}/`")
        _overview_setup(doc, camp, base)
        _overview_yields(doc, camp)
        folder = _rel(camp["folder"], base)
        for fig, caption in (("distributions.png", "distributions of M_e and peak pressure"),
                             ("yield.png", "yield per scenario")):
            if fig in camp["figures"] and (fig != "yield.png"
                                           or len(camp["spec"]["scenarios"]) > 1):
                doc.p(f"![{caption}]({folder}/figures/{fig})")
        _overview_sweeps(doc, camp, base)
        _overview_rank(doc, camp)
        scatter = [f for f in camp["figures"] if f.startswith("scatter_")]
        if scatter:
            doc.p("Metrics against the uncertain parameters: " + ", ".join(
                f"[{f[len('scatter_'):-4]}]({folder}/figures/{f})" for f in scatter) + ".")
    return doc


def write_overview(folders, out):
    """Write the overview Markdown of the campaign folders ``folders`` to ``out``, atomically.

    Parameters
    ----------
    folders : sequence of path-like
        Campaign folders (``erectctl campaign --out``), in the overview's order.
    out : path-like
        The Markdown file (e.g. ``reports/robustness.md``); links to the
        campaigns' reports and figures are relative to its folder.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    ParameterError
        No folder, or a folder that is no complete campaign (:func:`load_campaign`).
    """
    import pathlib

    from .._io import atomic_write_text
    from ..errors import ParameterError
    from .document import render_markdown
    if not folders:
        raise ParameterError("campaign overview: no campaign folder given")
    out = pathlib.Path(out)
    campaigns = [load_campaign(f) for f in folders]
    doc = build_overview(campaigns, base=out.parent, out=out.as_posix())
    text = render_markdown(doc, "figures")
    return atomic_write_text(out, text.rstrip("\n") + "\n")
