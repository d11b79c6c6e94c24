"""What our assumptions decide: the paper's claims against the values we had to choose.

The paper leaves several values to us (the pump command limit u_max, the
units of the network output, the width of the smoothed sign, the seal
friction, the charge supply) and gives others in a normalisation it does not
state (the adaptation gain Gamma).  Each assumption is swept by a campaign
of its own, a committed spec ``campaigns/assumptions_<name>.toml`` whose
output folder ``reports/campaigns/assumptions_<name>/`` this module reads
(plain data: ``campaign.json`` and ``summary.json``, through
:func:`erectctl.reports.overview.load_campaign`; never the campaign layer).

**The swept value** (:func:`assumption_axis`) is what the spec's scenarios
set of the base plant (``[scenarios.<name>.plant]``) and its variants set of
the gains (``gains = {field = value}``): the keys that the most (scenario,
variant) points set together are the axis, their first key's value the
abscissa (keys set together, e.g. ``cylinder.Fc1`` and ``cylinder.Fc2``,
must move together); the points that set other keys, or none, are listed
apart (e.g. RISE-TAS with its integral gain matched to the network's).  A
new assumption (the charge supply's ``charge.displacement``, say) is one
more spec file: no code.

**The claims** (:data:`CLAIMS`) are those of the comparison report that the
campaign's metrics decide, per case, judged on the median over the samples
of each controller's group (the sweeps have no uncertain parameter, one
sample, so the median is the run): RISE-NN-TAS tracks best and syncs best,
the tracking M_e, mu and sigma each rank RISE-NN-TAS < RISE-TAS < RFC-TAS <
PID-CC, each TAS controller syncs better than PID-CC, and RISE-NN-TAS
survives (tracking M_e at most :data:`erectctl.reports.studies.DIVERGED_DEG`).
The transient and network-fit claims need the series, which campaigns do
not keep: they are not judged here.

:func:`claim_range` turns the verdicts along the axis into the range where
a claim holds (runs of consecutive values), and every sentence of the
section (:func:`assumption_lines`) is computed from those numbers.

Layer: reports.  Imports :mod:`erectctl.reports.overview`, the studies'
threshold, the default gains and the figures adapter.
"""

import pathlib
from dataclasses import dataclass

from ..controllers.gainfile import GainSet
from ..controllers.gains import CONTROLLER_NAMES
from ..errors import ParameterError
from .format import format_optional as _g
from .studies import DIVERGED_DEG

__all__ = ["ClaimSpec", "CLAIMS", "ASSUMPTION_PREFIX", "assumption_axis", "point_metrics",
           "claim_verdicts", "claim_range", "assumption_data", "assumption_study",
           "assumption_figure_name", "write_assumption_figures", "assumption_lines",
           "TIE_RELATIVE"]

#: Name prefix of the assumption campaigns (spec ``campaigns/<prefix><name>.toml``,
#: folder ``reports/campaigns/<prefix><name>/``).
ASSUMPTION_PREFIX = "assumptions_"
_GAIN_PREFIX = "gains."
_COLORS = {"RISE-NN-TAS": "tab:blue", "RISE-TAS": "tab:orange", "RFC-TAS": "tab:green",
           "PID-CC": "tab:red"}
_TAS = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")


@dataclass(frozen=True)
class ClaimSpec:
    """One claim of the paper that a campaign's metrics decide.

    Attributes
    ----------
    key : str
    statement : str
    needs : tuple of str
        The controllers it compares (all must have run at a point).
    metric : str
        ``tracking`` or ``sync``: the metric its figure panel shows.
    """

    key: str
    statement: str
    needs: tuple
    metric: str

    def holds(self, m):
        """The verdict on ``m`` ({controller: {"tracking": {Me, mu, sigma}, "sync": {...}}},
        medians), None when a controller it needs did not run or has no value."""
        if any(c not in m or m[c] is None for c in self.needs):
            return None
        return _VERDICTS[self.key](m)


#: A controller "is below" another only by more than this fraction of the other's
#: value: closer than that, the two tie and a claim that one is lower does not hold
#: (under the SI reading of the network's units RISE-NN-TAS and RISE-TAS agree to six
#: digits, and the order of their seventh decides nothing).
TIE_RELATIVE = 1e-3


def _below(a, b):
    return a < b * (1.0 - TIE_RELATIVE)


def _lowest(m, kind):
    me = {c: v[kind]["Me"] for c, v in m.items() if v is not None}
    best = me.pop("RISE-NN-TAS")
    return all(_below(best, other) for other in me.values())


def _ranks(m, key):
    values = [m[c]["tracking"][key] for c in CONTROLLER_NAMES]
    return all(_below(a, b) for a, b in zip(values, values[1:]))


_VERDICTS = {
    "tracks_best": lambda m: _lowest(m, "tracking"),
    "syncs_best": lambda m: _lowest(m, "sync"),
    "rank_Me": lambda m: _ranks(m, "Me"),
    "rank_mu": lambda m: _ranks(m, "mu"),
    "rank_sigma": lambda m: _ranks(m, "sigma"),
    "tas_sync": lambda m: all(_below(m[c]["sync"]["Me"], m["PID-CC"]["sync"]["Me"])
                              for c in _TAS),
    "survives": lambda m: m["RISE-NN-TAS"]["tracking"]["Me"] <= DIVERGED_DEG,
}

#: The claims judged along each assumption.
CLAIMS = (
    ClaimSpec("tracks_best", "RISE-NN-TAS has the lowest tracking M_e", CONTROLLER_NAMES,
              "tracking"),
    ClaimSpec("syncs_best", "RISE-NN-TAS has the lowest sync M_e", CONTROLLER_NAMES, "sync"),
    ClaimSpec("rank_Me", "tracking M_e ranks RISE-NN-TAS < RISE-TAS < RFC-TAS < PID-CC",
              CONTROLLER_NAMES, "tracking"),
    ClaimSpec("rank_mu", "tracking mu ranks RISE-NN-TAS < RISE-TAS < RFC-TAS < PID-CC",
              CONTROLLER_NAMES, "tracking"),
    ClaimSpec("rank_sigma", "tracking sigma ranks RISE-NN-TAS < RISE-TAS < RFC-TAS < PID-CC",
              CONTROLLER_NAMES, "tracking"),
    ClaimSpec("tas_sync", "sync M_e of each TAS controller is below PID-CC's",
              _TAS + ("PID-CC",), "sync"),
    ClaimSpec("survives", f"RISE-NN-TAS survives (tracking M_e <= {DIVERGED_DEG:g} deg)",
              ("RISE-NN-TAS",), "tracking"),
)


# ---------------------------------------------------------------------------
# The axis of a sweep
# ---------------------------------------------------------------------------

def _settings(spec):
    """[(scenario, variant, {key: value})] of every point of the spec (dict)."""
    out = []
    for s in spec["scenarios"]:
        for v in spec["variants"]:
            values = dict(s.get("plant", {}))
            values.update({_GAIN_PREFIX + k: x for k, x in v.get("set_gains", {}).items()})
            out.append((s["name"], v["name"], values))
    return out


def _ours(spec, key):
    """The value of ``key`` in the campaign's base plant or gains (None if unknown)."""
    if key.startswith(_GAIN_PREFIX):
        table, _, name = key[len(_GAIN_PREFIX):].partition(".")
        gains = GainSet.from_dict(spec["gains"]) if spec.get("gains") else GainSet()
        value = getattr(getattr(gains, table), name, None)
        return getattr(value, "value", value)       # an enum's string
    group, _, name = key.partition(".")
    return spec.get("base", {}).get(group, {}).get(name)


def assumption_axis(spec):
    """The value that a campaign's points sweep.

    Parameters
    ----------
    spec : dict
        The spec as a dict (``campaign.json``'s ``spec``).

    Returns
    -------
    dict
        ``{"keys": [the keys set together], "fixed": {key: value} (keys the same
        points set to one value), "title", "numeric": bool, "points":
        [(value, scenario, variant)] (sorted when numeric, in the spec's order
        otherwise), "others": [(scenario, variant, {key: value})], "ours": the
        value of the point whose keys are all the campaign's own (its base plant's,
        its gains'; None when no point is), "base": {key: the campaign's own value}}``.

    Raises
    ------
    ParameterError
        When no point sets a value, when the keys set together do not move
        together (a point is not one value of one assumption), or when two
        points have the same value.
    """
    name = spec.get("name")
    points = _settings(spec)
    who, keys = _axis_keys(name, points)
    on_values = [values for scen, var, values in points if (scen, var) in who]
    fixed = {k: on_values[0][k] for k in keys if all(v[k] == on_values[0][k] for v in on_values)}
    keys = [k for k in keys if k not in fixed]
    if not keys:
        raise ParameterError(f"campaign {name!r}: its points set {', '.join(fixed)} to one "
                             f"value: it does not sweep them")
    on, others = _axis_points(name, points, who, keys)
    numeric = all(_is_number(v) for v, _s, _v in on)
    if numeric:
        on.sort(key=lambda p: p[0])
    title = keys[0] + (f" (with {', '.join(keys[1:])})" if len(keys) > 1 else "")
    if fixed:
        title += " (" + ", ".join(f"{k} = {_fmt(v)}" for k, v in fixed.items()) + ")"
    base = {k: _ours(spec, k) for k in keys + list(fixed)}
    return {"keys": keys, "fixed": fixed, "title": title, "numeric": numeric, "points": on,
            "others": others, "ours": _our_point(points, on, base), "base": base}


def _our_point(points, on, base):
    """The value of the point on the axis whose every key is the campaign's own (``base``:
    its base plant's, its gains'), None when none is."""
    settings = {(s, w): values for s, w, values in points}
    return next((v for v, s, w in on if all(settings[(s, w)].get(k) == base[k] for k in base)),
                None)


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _axis_keys(name, points):
    """(the points, the sorted keys) of the keys that the most points set together."""
    owners = {}
    for scen, var, values in points:
        for key in values:
            owners.setdefault(key, set()).add((scen, var))
    if not owners:
        raise ParameterError(f"campaign {name!r}: no scenario sets the plant "
                             f"([scenarios.<name>.plant]) and no variant sets gains "
                             f"(gains = {{...}}): it sweeps no assumption")
    groups = {}
    for key, who in owners.items():
        groups.setdefault(frozenset(who), []).append(key)
    who, keys = max(groups.items(), key=lambda kv: (len(kv[0]), -len(kv[1])))
    return who, sorted(keys)


def _axis_points(name, points, who, keys):
    """([(value, scenario, variant)] on the axis, [(scenario, variant, settings)] off it);
    refused when the keys do not move together or two points share a value."""
    on, others, seen = [], [], {}
    for scen, var, values in points:
        if (scen, var) not in who:
            others.append((scen, var, values))
            continue
        value = values[keys[0]]
        together = tuple(values[k] for k in keys)
        if seen.setdefault(value, together) != together:
            raise ParameterError(f"campaign {name!r}: {', '.join(keys)} do not move together "
                                 f"({keys[0]} = {value!r} with {together} and {seen[value]})")
        on.append((value, scen, var))
    if len(seen) != len(on):
        raise ParameterError(f"campaign {name!r}: two points set {keys[0]} to the same value; "
                             f"one point per value")
    return on, others


# ---------------------------------------------------------------------------
# Metrics and verdicts
# ---------------------------------------------------------------------------

def point_metrics(summary, scenario, variant, case):
    """{controller: {"tracking": {Me, mu, sigma}, "sync": {...}} (medians over the samples)
    or None (no run completed)} of one point and case, from the summary's groups."""
    out = {}
    for g in summary["groups"]:
        if (g["scenario"], g["variant"], g["case"]) != (scenario, variant, case):
            continue
        if g["tracking"]["Me"] is None:
            out[g["controller"]] = None
            continue
        out[g["controller"]] = {kind: {k: g[kind][k]["p50"] for k in ("Me", "mu", "sigma")}
                                for kind in ("tracking", "sync")}
    return out


def claim_verdicts(metrics):
    """{claim key: True, False or None (not judged)} for one point's :func:`point_metrics`."""
    return {c.key: c.holds(metrics) for c in CLAIMS}


def _fmt(value):
    return _g(value, 4) if isinstance(value, float) else str(value)


def _spans(values, flags, want):
    """Runs of consecutive values whose flag is ``want``, as text ("11 to 20", "9")."""
    runs, current = [], []
    for v, f in zip(values, flags):
        if f is want:
            current.append(v)
        elif current:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    return [_fmt(r[0]) if len(r) == 1 else f"{_fmt(r[0])} to {_fmt(r[-1])}" for r in runs]


def claim_range(values, flags, *, numeric=True, unit=""):
    """Where a claim holds along a sweep, in words, computed from the verdicts.

    Parameters
    ----------
    values : sequence
        The swept values, in the axis' order (sorted when numeric).
    flags : sequence of bool or None
        The verdict at each value (None: not judged).
    numeric : bool
        Consecutive values are ranges ("11 to 20") when True; listed otherwise.
    unit : str
        Appended to the values.

    Returns
    -------
    dict
        ``{"holds": n, "judged": n, "text"}``: "holds at all 7 values (8 to 20 V)",
        "holds nowhere (0 of 7 values: 8 to 20 V)", "holds at 11 to 20 V (4 of 7
        values); fails at 8 to 10 V", "not judged".
    """
    judged = [(v, f) for v, f in zip(values, flags) if f is not None]
    n = sum(1 for _v, f in judged if f)
    unit = f" {unit}" if unit else ""
    if not judged:
        return {"holds": 0, "judged": 0, "text": "not judged"}
    vals, flags = list(values), list(flags)

    def spans(want):
        # a value not judged breaks a run: it is not said to hold or fail
        if numeric:
            return ", ".join(_spans(vals, flags, want)) + unit
        return ", ".join(_fmt(v) for v, f in judged if f is want) + unit
    if n == len(judged):
        text = f"holds at all {n} values ({spans(True)})"
    elif n == 0:
        text = f"holds nowhere (0 of {len(judged)} values: {spans(False)})"
    else:
        text = f"holds at {spans(True)} ({n} of {len(judged)} values); fails at {spans(False)}"
    return {"holds": n, "judged": len(judged), "text": text}


# ---------------------------------------------------------------------------
# The study: every assumption campaign
# ---------------------------------------------------------------------------

def _unit(spec, key):
    """The unit of a swept key (its field's metadata), "" when unknown or dimensionless."""
    from dataclasses import fields as _fields

    from ..controllers.gains import Gains
    from ..model.parameters import GROUPS
    if key.startswith(_GAIN_PREFIX):
        table, _, name = key[len(_GAIN_PREFIX):].partition(".")
        group = Gains if table == "rise" else None
    else:
        table, _, name = key.partition(".")
        group = GROUPS.get(table)
    if group is None:
        return ""
    meta = {f.name: f.metadata for f in _fields(group)}.get(name, {})
    unit = meta.get("unit", "")
    return "" if unit == "-" else unit


def assumption_data(camp):
    """The section's data of one campaign (a :func:`erectctl.reports.overview.load_campaign`
    dict).

    Returns
    -------
    dict
        ``{"name", "folder", "axis", "unit", "cases", "controllers", "points":
        [{"value", "scenario", "variant", "case", "metrics", "verdicts"}],
        "others": [{"scenario", "variant", "settings", "case", "metrics"}],
        "ranges": {(claim key, case): claim_range dict}, "at_ours": {(claim key,
        case): bool or None}}``.
    """
    spec, summary = camp["spec"], camp["summary"]
    axis = assumption_axis(spec)
    unit = _unit(spec, axis["keys"][0])
    cases = [int(c) for c in spec["cases"]]
    points, others = [], []
    for case in cases:
        for value, scen, var in axis["points"]:
            m = point_metrics(summary, scen, var, case)
            points.append({"value": value, "scenario": scen, "variant": var, "case": case,
                           "metrics": m, "verdicts": claim_verdicts(m)})
        for scen, var, settings in axis["others"]:
            others.append({"scenario": scen, "variant": var, "settings": settings,
                           "case": case, "metrics": point_metrics(summary, scen, var, case)})
    ranges, at_ours = {}, {}
    for claim in CLAIMS:
        for case in cases:
            row = [p for p in points if p["case"] == case]
            ranges[(claim.key, case)] = claim_range(
                [p["value"] for p in row], [p["verdicts"][claim.key] for p in row],
                numeric=axis["numeric"], unit=unit)
            ours = [p for p in row if p["value"] == axis["ours"]]
            at_ours[(claim.key, case)] = ours[0]["verdicts"][claim.key] if ours else None
    return {"name": camp["name"], "folder": camp["folder"], "axis": axis, "unit": unit,
            "cases": cases, "controllers": list(spec["controllers"]), "points": points,
            "others": others, "ranges": ranges, "at_ours": at_ours}


def assumption_study(entries):
    """The data of every assumption campaign.

    Parameters
    ----------
    entries : sequence of dict
        ``{"name", "spec" (the spec file), "folder", "state"}``, ``state`` one of
        ``"ok"`` (the folder holds the spec's campaign), ``"missing"`` (not run)
        or ``"stale"`` (the folder holds another version of the spec).

    Returns
    -------
    list of dict
        :func:`assumption_data` of each ``ok`` entry, with ``spec`` and
        ``state``; the others as ``{"name", "spec", "folder", "state"}``.
    """
    from .overview import load_campaign
    out = []
    for e in entries:
        item = dict(e)
        if e["state"] == "ok":
            item.update(assumption_data(load_campaign(e["folder"])))
        out.append(item)
    return out


# ---------------------------------------------------------------------------
# Figures and text
# ---------------------------------------------------------------------------

def assumption_figure_name(name):
    """File name of the figure of the assumption campaign ``name``."""
    return f"assumption_{name.removeprefix(ASSUMPTION_PREFIX)}.png"


def _figure(data):
    import numpy as np

    from ..figures import agg_figure
    axis, cases = data["axis"], data["cases"]
    fig = agg_figure(figsize=(10.0, 3.2 * len(cases)))
    axes = fig.subplots(len(cases), 2, squeeze=False)
    values = [v for v, _s, _w in axis["points"]]
    if axis["numeric"]:
        xs = np.array(values, dtype=float)
        log_x = bool(np.all(xs > 0) and xs.max() / xs.min() >= 20.0)
    else:
        xs, log_x = np.arange(len(values), dtype=float), False
    label = axis["title"] + (f" [{data['unit']}]" if data["unit"] else "")
    for ci, case in enumerate(cases):
        row = [p for p in data["points"] if p["case"] == case]
        for mi, kind in enumerate(("tracking", "sync")):
            ax = axes[ci, mi]
            for c in data["controllers"]:
                y = [np.nan if p["metrics"].get(c) is None else p["metrics"][c][kind]["Me"]
                     for p in row]
                # categories (a string axis) are points, not a line through them
                ax.plot(xs, y, "o-" if axis["numeric"] else "o", color=_COLORS.get(c), ms=4,
                        lw=1.3, label=c)
            if kind == "tracking":
                ax.axhline(DIVERGED_DEG, color="k", ls=":", lw=1,
                           label=f"diverged above {DIVERGED_DEG:g} deg")
            if axis["ours"] in values:
                ax.axvline(xs[values.index(axis["ours"])], color="0.5", ls="--", lw=1,
                           label="ours")
            ax.set_yscale("log")
            if log_x:
                ax.set_xscale("log")
            if not axis["numeric"]:
                ax.set_xticks(xs, [str(v) for v in values])
                ax.set_xlim(-0.5, len(values) - 0.5)
            ax.set_xlabel(label)
            ax.set_ylabel(f"{kind} M_e [{'deg' if kind == 'tracking' else 'mm'}]")
            ax.set_title(f"case {case}: {kind} M_e", fontsize=10)
            ax.grid(True, alpha=0.3)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside upper center", ncol=min(6, len(names)), fontsize=7)
    return fig


def write_assumption_figures(study, fig_dir, *, output, dpi=90):
    """Draw each assumption's figure into the :class:`erectctl._io.OutputSet` ``output``
    (whose root holds ``fig_dir``); {campaign name: path}."""
    out = {}
    fig_dir = pathlib.Path(fig_dir)
    for data in study:
        if data["state"] != "ok":
            continue
        path = fig_dir / assumption_figure_name(data["name"])
        out[data["name"]] = output.save_figure(path.relative_to(output.root), _figure(data),
                                               dpi=dpi)
    return out


def _metric_text(m):
    if m is None:
        return "-"
    return f"{_g(m['tracking']['Me'], 4)} deg / {_g(m['sync']['Me'], 4)} mm"


def _verdict(flag):
    return {True: "holds", False: "fails", None: "not judged"}[flag]


def _command(item):
    return (f"erectctl campaign {pathlib.PurePath(item['spec']).as_posix()} --out "
            f"{pathlib.PurePath(item['folder']).as_posix()}")


def _summary_table(runs):
    """Markdown lines: claim x assumption, where the claim holds at our value."""
    cases = sorted({c for d in runs for c in d["cases"]})
    head = ["claim", "case"] + [d["axis"]["title"] for d in runs]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for claim in CLAIMS:
        for case in cases:
            cells = []
            for d in runs:
                r = d["ranges"].get((claim.key, case))
                if r is None or not r["judged"]:
                    cells.append("-")
                    continue
                ours = d["at_ours"].get((claim.key, case))
                cells.append(f"{r['holds']} of {r['judged']}"
                             + ("" if ours is None else f"; ours: {_verdict(ours)}"))
            lines.append(f"| {claim.statement} | {case} | " + " | ".join(cells) + " |")
    return lines


def _decided_by(runs):
    """Sentences, one per claim: per case, the assumptions whose value decides it (it
    holds at some of their swept values and fails at others), or that none does."""
    out = []
    for claim in CLAIMS:
        parts = []
        for case in sorted({c for d in runs for c in d["cases"]}):
            judged = [(d, d["ranges"][(claim.key, case)]) for d in runs
                      if d["ranges"].get((claim.key, case), {"judged": 0})["judged"]]
            split = [d["axis"]["title"] for d, r in judged if 0 < r["holds"] < r["judged"]]
            if split:
                parts.append(f"case {case}: decided by {', '.join(split)}")
            elif judged:
                held = {r["holds"] > 0 for _d, r in judged}
                word = ("holds" if held == {True} else "fails" if held == {False}
                        else "holds under some and fails under others")
                parts.append(f"case {case}: {word} at every swept value of all "
                             f"{len(judged)}, decided by none")
        if parts:
            out.append(f"\"{claim.statement}\": " + "; ".join(parts) + ".")
    return out


def assumption_lines(study, figures):
    """Markdown lines of the section "What our assumptions decide".

    Parameters
    ----------
    study : list of dict
        :func:`assumption_study`.
    figures : dict
        {campaign name: figure path relative to the report}.
    """
    out = ["## What our assumptions decide", "",
           "Each value below is ours, not the paper's (or the paper's in a normalisation it "
           "does not state); each is swept by a committed campaign spec, and each claim of "
           "the paper that the campaign metrics decide is judged at every swept value, per "
           "case, on the median over the samples of each controller (the sweeps have no "
           "uncertain parameter: one run per value). The transient and network-fit claims "
           "need the time series, which campaigns do not keep: they are not judged here. "
           f"A run with tracking M_e above {DIVERGED_DEG:g} deg has diverged. A controller "
           f"is lower than another only by more than {TIE_RELATIVE:.1%} of the other's "
           "value; closer, the two tie and the claim that one is lower does not hold.", ""]
    runs = [d for d in study if d["state"] == "ok"]
    for d in study:
        if d["state"] != "ok":
            why = ("has not been run" if d["state"] == "missing"
                   else "holds the results of another version of the spec (stale)")
            out += [f"- `{d['name']}`: {pathlib.PurePath(d['folder']).as_posix()} {why}; "
                    f"`{_command(d)}` then `erectctl compare` show it.", ""]
    if not runs:
        return out + ["No assumption campaign has results yet.", ""]
    out += ["### Where each claim holds", "",
            "Per claim and case: at how many of each assumption's swept values it holds, and "
            "whether it holds at our value.", ""] + _summary_table(runs) + [""]
    out += ["Which assumptions decide each claim (it holds at some of their swept values "
            "and fails at others):", ""] + [f"- {s}" for s in _decided_by(runs)] + [""]
    for d in runs:
        out += _assumption_block(d, figures.get(d["name"]))
    return out


def _assumption_block(d, figure):
    """Markdown lines of one assumption: set-up, figure, claims, metrics."""
    axis, unit = d["axis"], (f" {d['unit']}" if d["unit"] else "")
    base = ", ".join(f"{k} = {_fmt(v)}" for k, v in axis["base"].items())
    ours = (f"{_fmt(axis['ours'])}{unit}" if axis["ours"] is not None
            else f"not one of the swept points ({base})")
    out = [f"### {axis['title']}", "",
           f"Campaign `{d['name']}` (`{_command(d)}`): {len(axis['points'])} values of "
           f"{axis['title']}; ours: {ours}.", ""]
    if figure is not None:
        out += [f"![{axis['title']}]({pathlib.PurePath(figure).as_posix()})", "",
                f"*Tracking and sync M_e against {axis['title']}, one line per controller "
                f"(median over the samples); dotted: the divergence threshold "
                f"{DIVERGED_DEG:g} deg; dashed: our value.*", ""]
    out += ["| claim | case | where it holds | at our value |", "|---|---|---|---|"]
    out += [f"| {claim.statement} | {case} | {d['ranges'][(claim.key, case)]['text']} | "
            f"{_verdict(d['at_ours'][(claim.key, case)])} |"
            for claim in CLAIMS for case in d["cases"]]
    return out + [""] + _metrics_table(d) + [""]


def _metrics_table(d):
    """Markdown lines: tracking and sync M_e of every controller at every point, then the
    points off the axis."""
    ctl = d["controllers"]
    out = [f"| {d['axis']['title']} | case | "
           + " | ".join(f"{c} tracking / sync M_e" for c in ctl) + " |",
           "|---|---|" + "---|" * len(ctl)]
    for p in d["points"]:
        out.append(f"| {_fmt(p['value'])} | {p['case']} | "
                   + " | ".join(_metric_text(p["metrics"].get(c)) for c in ctl) + " |")
    for o in d["others"]:
        what = ", ".join(f"{k} = {_fmt(v)}" for k, v in o["settings"].items()) or "as shipped"
        out.append(f"| off the axis: {o['variant']} / {o['scenario']} ({what}) | {o['case']} | "
                   + " | ".join(_metric_text(o["metrics"].get(c)) for c in ctl) + " |")
    return out
