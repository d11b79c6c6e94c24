"""``summary.json`` of a campaign: yields, percentiles and the rank stability.

:func:`summarize` reads the results table (one row per run) and returns a
JSON-ready dict::

    {"campaign", "fingerprint", "runs", "failures", "errors", "passed",
     "groups": [{"scenario", "variant", "controller", "case", "count", "failures",
                 "errors", "yield",
                 "tracking": {"Me": {"p5", "p50", "p95", "max"}, "mu": {...},
                              "sigma": {...}},
                 "sync": {...}, "peak_pressure_MPa": {...}, "pump_saturation_s": {...},
                 "relief_open": fraction, "failed_checks": {threshold: count}}],
     "rank_stability": {"tracking": {"order", "samples", "holds", "fraction",
                                     "groups": [...], "variants": [...]},
                        "sync": {...}} or null}

Failures are runs that did not pass (errors included); ``yield`` is the
fraction that passed; the percentiles (numpy's linear interpolation) are over
the runs that completed, ``null`` when none did.  The rank stability is the
fraction of samples (per case, scenario and variant, then over all) in which
the controllers' M_e are in the paper's order (Tables 2-5: RISE-NN-TAS <
RISE-TAS < RFC-TAS < PID-CC for both tracking and synchronisation),
restricted to the controllers of the campaign; a sample counts when every
one of them completed.

A variant may run a subset of the campaign's controllers (``controllers =
[...]`` of ``[variants.<name>]``): its groups (and its row of
``"variants"``) judge the paper's order of its own controllers, and a
variant with fewer than two has no ranking.  The overall ``samples``,
``holds`` and ``fraction`` are over the variants that run every controller
of the campaign (those whose order is the top-level ``order``); null when
none does.

Layer: campaign.  Imports the reports layer (the paper's tables).
"""

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..reports.tables import PAPER_TABLES

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["summarize", "paper_order", "percentiles", "rank_stability", "STATS"]

#: The statistics of every metric in the summary.
STATS = ("p5", "p50", "p95", "max")
_KINDS = ("tracking", "sync")


def _float(value):
    v = float(value)
    return None if math.isnan(v) else v


def percentiles(values):
    """{p5, p50, p95, max} of the finite ``values``, or None if there are none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    p5, p50, p95 = np.percentile(v, [5.0, 50.0, 95.0])
    return {"p5": float(p5), "p50": float(p50), "p95": float(p95), "max": float(np.max(v))}


def paper_order(kind, case, controllers):
    """The paper's order (smallest M_e first) of ``controllers`` for ``kind`` on ``case``."""
    table = PAPER_TABLES[(case, kind)]
    return sorted((c for c in controllers if c in table), key=lambda c: table[c][0])


def _variant_runs(spec):
    """{variant name: its controllers, in the campaign's order} of the spec dict."""
    ctl = list(spec["controllers"])
    out = {}
    for v in spec["variants"]:
        subset = v.get("controllers")
        out[v["name"]] = ctl if subset is None else [c for c in ctl if c in subset]
    return out


def rank_stability(table, controllers, cases, variants=None):
    """In what fraction of samples the paper's order of ``controllers`` holds.

    Parameters
    ----------
    table : pandas.DataFrame
        The results table.
    controllers, cases : sequence
        Of the campaign, in its order.
    variants : dict, optional
        {variant name: its controllers} for the variants that run a subset
        of ``controllers`` (default: every variant runs all of them).

    Returns
    -------
    dict or None
        ``{kind: {"order", "samples", "holds", "fraction", "groups",
        "variants"}}`` for kind in tracking, sync; None when no variant runs
        two of the paper's controllers or more (user controllers are left
        out).  The order is that of the first case for all the campaign's
        controllers; the totals are over the variants
        that run all of them; each group and each row of ``"variants"``
        (``{"variant", "controllers", "order", "samples", "holds",
        "fraction"}``) gives its own.
    """
    variants = dict(variants or {})
    done = table[table["error"] == ""]
    names = list(dict.fromkeys(done["variant"].tolist() + list(variants)))

    def paper(names):
        # a user's controller has no place in the paper's order
        return [c for c in names if c in PAPER_TABLES[(1, "tracking")]]

    def runs(variant):
        return paper(variants.get(variant, controllers))

    if max((len(runs(v)) for v in names), default=len(controllers)) < 2:
        return None
    full = paper(controllers)
    out = {}
    for kind in _KINDS:
        metric = f"{kind}_Me"
        groups = []
        per_variant = {}
        total = holds = 0
        for (case, scenario, variant), sub in done.groupby(["case", "scenario", "variant"],
                                                           sort=False):
            own = runs(variant)
            if len(own) < 2:
                continue
            order = paper_order(kind, case, own)
            wide = sub.pivot_table(index="sample", columns="controller", values=metric,
                                   aggfunc="first")
            wide = wide.reindex(columns=order).dropna()
            values = wide.to_numpy()
            ok = (np.all(np.diff(values, axis=1) > 0, axis=1) if values.size
                  else np.zeros(0, bool))
            n, k = int(values.shape[0]), int(np.count_nonzero(ok))
            groups.append({"case": int(case), "scenario": scenario, "variant": variant,
                           "order": order, "samples": n, "holds": k,
                           "fraction": k / n if n else None})
            row = per_variant.setdefault(variant, {
                "variant": variant, "controllers": own,
                "order": paper_order(kind, cases[0], own), "samples": 0, "holds": 0})
            row["samples"] += n
            row["holds"] += k
            if own == full:
                total += n
                holds += k
        rows = []
        for row in per_variant.values():
            row["fraction"] = row["holds"] / row["samples"] if row["samples"] else None
            rows.append(row)
        out[kind] = {"order": paper_order(kind, cases[0], full), "samples": total,
                     "holds": holds, "fraction": holds / total if total else None,
                     "groups": groups, "variants": rows}
    return out


def _group(sub):
    done = sub[sub["error"] == ""]
    count = int(len(sub))
    passed = int(np.count_nonzero(sub["passed"].to_numpy(bool)))
    checks = {}
    for text in sub["failed_checks"]:
        for name in filter(None, text.split(";")):
            checks[name] = checks.get(name, 0) + 1
    out = {"count": count, "failures": count - passed, "errors": int(count - len(done)),
           "yield": passed / count if count else None}
    for kind in _KINDS:
        out[kind] = {m: percentiles(done[f"{kind}_{m}"]) for m in ("Me", "mu", "sigma")}
    out["peak_pressure_MPa"] = percentiles(done["peak_pressure_MPa"])
    out["pump_saturation_s"] = percentiles(done["pump_saturation_s"])
    out["relief_open"] = (float(np.mean(done["relief_open"].to_numpy(bool)))
                          if len(done) else None)
    out["failed_checks"] = dict(sorted(checks.items()))
    return out


def summarize(table: "pd.DataFrame", spec: Mapping[str, Any]) -> dict[str, object]:
    """The summary dict of a campaign (see the module docstring).

    Parameters
    ----------
    table : pandas.DataFrame
        The results table, sorted by run.
    spec : dict
        :meth:`CampaignSpec.as_dict` (plus ``"fingerprint"`` if known).
    """
    groups = []
    scen = [s["name"] for s in spec["scenarios"]]
    per_variant = _variant_runs(spec)
    for s in scen:
        for v, controllers in per_variant.items():
            for c in controllers:
                for k in spec["cases"]:
                    sub = table[(table["scenario"] == s) & (table["variant"] == v)
                                & (table["controller"] == c) & (table["case"] == k)]
                    groups.append({"scenario": s, "variant": v, "controller": c,
                                   "case": int(k), **_group(sub)})
    runs = int(len(table))
    passed = int(np.count_nonzero(table["passed"].to_numpy(bool)))
    return {
        "campaign": spec["name"], "fingerprint": spec.get("fingerprint"),
        "runs": runs, "failures": runs - passed,
        "errors": int(np.count_nonzero(table["error"].to_numpy() != "")),
        "passed": passed, "thresholds": spec["thresholds"],
        "groups": groups,
        "rank_stability": rank_stability(table, spec["controllers"], spec["cases"],
                                         per_variant),
    }
