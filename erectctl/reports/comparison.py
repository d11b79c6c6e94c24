"""The paper's comparison (Zhu et al. 2022, Section 4): tables, figures and checks.

This module runs the four controllers on an erection case with
:func:`erectctl.simulate`, and turns the runs into

* the performance tables of the paper's Tables 2-5 (:func:`format_tables`,
  :func:`summary_json`), tracking error theta - x1d in [deg] and
  synchronisation error x_p1 - x_p2 in [mm] (the paper states no units; we
  read its tables in the same units and say so wherever they are shown);
* the figures of the paper's Figures 10-17 (:func:`write_figures`);
* an automatic check of the paper's claims (:func:`check_claims`) and a
  discussion of where and why the runs differ from the paper, computed from
  the runs (:func:`discussion`);
* the Markdown report ``reports/paper_comparison.md`` (:func:`write_comparison`,
  or the ``erectctl compare`` command).

No model equation lives here: the lumped uncertainty the network is meant to
learn (:func:`lumped_uncertainty`) is evaluated with the package's own plant
and nominal-model functions along a run.

Definitions used by the checks (chosen before looking at the results):

* **event instants**: the stage change is the first instant either
  cylinder's first stage comes within :data:`erectctl.simulation.EVENT_MARGIN`
  of its extended stop; in position, the same for the second stage
  (:class:`erectctl.simulation.OpenLoopEvents` applied to the closed-loop
  outputs);
* **transient ratio**: the largest |theta - x1d| within
  +-:data:`TRANSIENT_WINDOW` of an event instant divided by the median
  |theta - x1d| over all samples outside the windows of both events; the
  transient is "visible" when the ratio is at least :data:`TRANSIENT_FACTOR`;
* **network fit**: Pearson's correlation coefficient between the network's
  thrust and the lumped uncertainty over :data:`NN_SKIP` <= t <= t_end (the
  weights start at zero); the estimate "follows" when it is at least
  :data:`NN_CORRELATION_MIN`.

Examples
--------
>>> from erectctl import reports
>>> runs = reports.run_case(1, t_final=2.0)              # doctest: +SKIP
>>> print(reports.format_tables(runs))                   # doctest: +SKIP
"""


import math
import os
import pathlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .._io import OutputSet, check_output_dir
from .._version import __version__
from ..controllers.gains import CONTROLLER_NAMES, Gains, PIDGains
from ..model.sensors import MEASUREMENT_NAMES, Sensors, realistic_sensors
from ..simulation import DT_OUT, SETTLE
from .assumptions import assumption_figure_name, assumption_lines, assumption_study, \
    write_assumption_figures
from .comparison_figures import ENERGY_FIGURE, figure_files, write_energy_figure, write_figures
from .discussion import discussion
from .format import ERROR_LABELS, ERROR_UNITS, INDEX_METRICS, sig4
from .runs import (
    FIGURE_NAMES,
    NN_CORRELATION_MIN,
    NN_SKIP,
    PAPER_TABLE_NUMBERS,
    PAPER_TABLES,
    TAS_CONTROLLERS,
    TRANSIENT_FACTOR,
    TRANSIENT_WINDOW,
    correlation,
    lumped_uncertainty,
    nn_correlation,
    paper_figure_ref,
    rise_integral_thrust,
    run_case,
    transient_ratios,
)
from .runs import CaseRuns
from .studies import (COLLISION_CONTROLLERS, DIVERGED_DEG, antiwindup_study, collision_study,
                      energy_audit, network_study, sampled_study)
from .study_sections import (antiwindup_lines, collision_lines, energy_lines, network_lines,
                             sampled_lines)

__all__ = ["Claim", "format_tables", "summary_json", "check_claims", "study_claims",
           "discussion", "build_report", "write_comparison", "REPORT_NAME", "FIGURE_DIR"]

#: File name of the report in its directory.
REPORT_NAME = "paper_comparison.md"
#: Folder of its figures, relative to the report.
FIGURE_DIR = "figures"


def format_tables(runs: CaseRuns) -> str:
    """The tables of a case like the paper's Tables 2-5, as plain text.

    Parameters
    ----------
    runs : CaseRuns

    Returns
    -------
    str
        Two tables (tracking [deg], synchronisation [mm]) of M_e, mu, sigma.
    """
    lines = []
    how = f"{runs.engine} engine"
    sampling = getattr(runs, "sampling", None)
    if sampling is not None:
        how += (f", controllers sampled every {1e3 * sampling['sample_time']:g} ms with a "
                f"{1e3 * sampling['delay']:g} ms delay, {_sensors_label(sampling['sensors'])}")
    for kind in ("tracking", "sync"):
        unit = ERROR_UNITS[kind]
        number = PAPER_TABLE_NUMBERS[(runs.case, kind)]
        lines.append(f"Case {runs.case}: {ERROR_LABELS[kind]} [{unit}] "
                     f"(cf. paper Table {number}; {how})")
        header = f"{'controller':<13}" + "".join(
            f"{label + ' [' + unit + ']':>16}" for _key, label in INDEX_METRICS)
        lines.append(header)
        lines.append("-" * len(header))
        for name, res in runs.results.items():
            m = getattr(res, kind)
            lines.append(f"{name:<13}" + "".join(f"{sig4(getattr(m, key)):>16}"
                                                 for key, _label in INDEX_METRICS))
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def summary_json(runs: CaseRuns) -> dict[str, object]:
    """The JSON object of ``erectctl simulate --json`` for one case.

    Returns
    -------
    dict
        ``{"case": n, "engine": ..., "ok": bool, "results":
        [SimulationResult.summary(), ...]}``; ``ok`` is True when every run
        is (no fatal warning: each load lifted and erected, each integration
        reached the end); ``"gains"`` holds the gain set's TOML tables when
        the runs did not use the paper's gains; ``"sampling"`` holds
        ``{"sample_time", "delay"}`` [s] and ``"sensors"`` (each measurement's
        ``{noise_sd, bias, resolution}`` in its unit, or null for a missing
        rate sensor, and ``rate_filter`` [s], ``seed``) of sampled runs.
    """
    results = [res.summary() for res in runs.results.values()]
    out = {"case": runs.case, "engine": runs.engine,
           "ok": all(r["ok"] for r in results), "results": results}
    gains = getattr(runs, "gains", None)
    if gains is not None:
        out["gains"] = gains.to_dict()
    if getattr(runs, "sampling", None) is not None:
        out["sampling"] = _sampling_json(runs.sampling)
    return out


def _sensors_label(sens):
    if sens is None or sens == Sensors(seed=sens.seed):
        return "ideal sensors"
    if sens == realistic_sensors(sens.seed):
        return f"realistic sensors (seed {sens.seed})"
    return "user-defined sensors"


def _sampling_json(sampling):
    sens = sampling["sensors"]
    out = {"sample_time": sampling["sample_time"], "delay": sampling["delay"]}
    if sens is not None:
        out["sensors"] = {name: (None if getattr(sens, name) is None else
                                 {k: getattr(getattr(sens, name), k)
                                  for k in ("noise_sd", "bias", "resolution")})
                          for name in MEASUREMENT_NAMES}
        out["sensors"].update(rate_filter=sens.rate_filter, seed=sens.seed)
    return out



# ---------------------------------------------------------------------------
# Claims and discussion
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Claim:
    """One claim of the paper checked against the runs.

    Attributes
    ----------
    case : int
    statement : str
    passed : bool
    evidence : str
        The numbers the verdict rests on.
    """

    case: int
    statement: str
    passed: bool
    evidence: str

    @property
    def verdict(self) -> str:
        """``"PASS"`` or ``"FAIL"``."""
        return "PASS" if self.passed else "FAIL"


def check_claims(runs: CaseRuns) -> list[Claim]:
    """Check the paper's claims of Section 4 on the runs of one case.

    The claims (each only when the controllers it names were run):

    * tracking M_e, mu and sigma each rank RISE-NN-TAS < RISE-TAS < RFC-TAS < PID-CC;
    * the synchronisation M_e of every TAS controller is below PID-CC's;
    * the stage-change and the in-position transients are visible in the
      tracking errors of every controller (:func:`transient_ratios`);
    * the network's estimate follows the lumped uncertainty
      (:func:`nn_correlation` >= :data:`NN_CORRELATION_MIN`).

    Parameters
    ----------
    runs : CaseRuns

    Returns
    -------
    list of Claim
    """
    res, case, claims = runs.results, runs.case, []
    if all(name in res for name in CONTROLLER_NAMES):
        for key, label in INDEX_METRICS:
            values = [getattr(res[name].tracking, key) for name in CONTROLLER_NAMES]
            ok = all(a < b for a, b in zip(values, values[1:]))
            claims.append(Claim(case, f"tracking {label} ranks RISE-NN-TAS < RISE-TAS < "
                                      f"RFC-TAS < PID-CC", ok,
                                " vs ".join(f"{sig4(v)}" for v in values) + " deg"))
    if "PID-CC" in res and any(name in res for name in TAS_CONTROLLERS):
        pid = res["PID-CC"].sync.Me
        parts, ok = [], True
        for name in TAS_CONTROLLERS:
            if name in res:
                me = res[name].sync.Me
                ok &= me < pid
                parts.append(f"{name} {sig4(me)} {'<' if me < pid else '>='} {sig4(pid)}")
        claims.append(Claim(case, "sync M_e of each TAS controller is below PID-CC's", ok,
                            "; ".join(parts) + " mm"))
    ratios = {name: transient_ratios(r, runs.params) for name, r in res.items()}
    for what in ("stage change", "in position"):
        parts, ok = [], True
        for name, tr in ratios.items():
            x = tr[what]
            ok &= x.visible
            parts.append(f"{name} {sig4(x.ratio)} (t = {sig4(x.time)} s)")
        if parts:
            claims.append(Claim(
                case, f"the {what} transient is visible in the tracking error of every "
                      f"controller (ratio >= {TRANSIENT_FACTOR:g})", ok, "; ".join(parts)))
    if "RISE-NN-TAS" in res:
        r = res["RISE-NN-TAS"]
        actual = lumped_uncertainty(r, runs.params, runs.nominal)
        rho = nn_correlation(r, actual)
        evidence = f"r = {rho:.3f} over {NN_SKIP:g}-{r.t_end:.2f} s"
        if "RISE-TAS" in res:
            # any integrator of z2 follows a slowly varying uncertainty: RISE-TAS's
            # RISE integral, which is no function approximator, is the yardstick
            rt = res["RISE-TAS"]
            m = (rt.t >= NN_SKIP) & (rt.t <= rt.t_end)
            rho_i = correlation(lumped_uncertainty(rt, runs.params, runs.nominal)[m],
                                 rise_integral_thrust(rt, runs.params, runs.nominal)[m])
            evidence += (f"; RISE-TAS's RISE integral, a plain integrator of z2, follows "
                         f"its lumped uncertainty at r = {rho_i:.3f}, so the criterion "
                         f"does not tell a network from an integrator")
        claims.append(Claim(
            case, f"the network estimate follows the lumped uncertainty "
                  f"(correlation >= {NN_CORRELATION_MIN:g} over {NN_SKIP:g} s <= t <= t_end)",
            math.isfinite(rho) and rho >= NN_CORRELATION_MIN, evidence))
    return claims


def study_claims(collision, network):
    """The claims the studies check, per case: the collision compensation lowers the
    event peaks (mode "events" against "off") of RISE-TAS and RISE-NN-TAS, and the
    network beats RISE-TAS with the same integral gain (paper and designed centres,
    tracking M_e, mu and sigma).

    Parameters
    ----------
    collision : CollisionStudy
    network : NetworkStudy

    Returns
    -------
    list of Claim
    """
    claims = []
    lam = collision.default_lambda
    for case in sorted({r.case for r in collision.rows}):
        for field, what in (("stage_change", "stage-change"), ("in_position", "in-position")):
            parts, ok = [], True
            for name in COLLISION_CONTROLLERS:
                try:
                    off = collision.row(case, name, "off")
                    on = collision.row(case, name, "events", lam)
                except KeyError:
                    continue
                a, b = getattr(off, field), getattr(on, field)
                lost = " (the run diverges)" if max(off.Me, on.Me) > DIVERGED_DEG else ""
                # lower by more than 1 % and in runs that track: rounding-level changes
                # and diverged runs do not count as the compensation helping
                ok &= b < 0.99 * a and not lost
                parts.append(f"{name} {sig4(a)} -> {sig4(b)} deg{lost}")
            if parts:
                claims.append(Claim(
                    case, f"the collision compensation lowers the {what} peak of RISE-TAS "
                          f"and RISE-NN-TAS by more than 1 % in runs that track (largest "
                          f"|theta - x1d| within +-{TRANSIENT_WINDOW:g} s; off -> events, "
                          f"lambda = {lam:.3g})",
                    ok, "; ".join(parts)))
    for case in sorted({r.case for r in network.rows}):
        base = network.row(case, "RISE-TAS gain-matched")
        for label in ("RISE-NN-TAS paper centres", "RISE-NN-TAS designed centres"):
            r = network.row(case, label)
            keys = ("Me", "mu", "sigma")
            ok = all(getattr(r.tracking, k) < getattr(base.tracking, k) for k in keys)
            claims.append(Claim(
                case, f"{label} beats RISE-TAS with its integral gain matched to the "
                      f"network's (tracking M_e, mu and sigma)", ok,
                ", ".join(f"{k} {sig4(getattr(r.tracking, k))} vs "
                          f"{sig4(getattr(base.tracking, k))}" for k in keys) + " deg"))
    return claims


# ---------------------------------------------------------------------------
# The Markdown report
# ---------------------------------------------------------------------------

_FIGURE_CAPTIONS = {
    "tracking": "Reference x1d and erection angle theta [deg] under RISE-NN-TAS, and the "
                "tracking error theta - x1d [deg].",
    "tracking_errors": "Tracking errors theta - x1d [deg] of the four controllers (each "
                       "panel on its own scale).",
    "sync_errors": "Synchronisation errors x_p1 - x_p2 [mm] of the four controllers.",
    "nn_estimate": "Network estimate Jbar0 W_hat^T h [kN] against the lumped uncertainty "
                   "Delta_d = Jbar0(x1) (theta_ddot_true - theta_ddot_nominal) [kN]: the plant's "
                   "acceleration at the recorded state minus the one the controller's nominal "
                   "model predicts from the measured angle, rate and pressures, in thrust "
                   "units (see `erectctl.reports.lumped_uncertainty`).",
    "inputs": "Pump commands u1, u2 [V] of RISE-NN-TAS before the pumps' +-u_max saturation.",
}


def _md_table(runs, kind):
    unit = ERROR_UNITS[kind]
    paper = PAPER_TABLES[(runs.case, kind)]
    head = ["controller"] + [f"{label} ours [{unit}]" if i % 2 == 0 else f"{label} paper"
                             for _key, label in INDEX_METRICS for i in (0, 1)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, r in runs.results.items():
        m = getattr(r, kind)
        cells = [name]
        for k, (key, _label) in enumerate(INDEX_METRICS):
            cells += [sig4(getattr(m, key)), f"{paper[name][k]:.4f}" if name in paper else "-"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _diagnostics_section(runs):
    """Markdown lines: the verdict and the warnings of each run of a case."""
    out = [f"### Run diagnostics, case {runs.case}", "",
           "What `erectctl.simulation.diagnostics` found in each run (thresholds in its "
           "docstring: relief valve within 2 eps_p of cracking, |u| >= u_max, chamber "
           "below P_min + 0.1 MPa); a run is ok when its load lifted, reached the end "
           "angle and the integration reached the end.", ""]
    for name, res in runs.results.items():
        events = [r for r in res.diagnostics if r not in res.warnings]
        when = "; ".join(f"{r.kind.replace('_', ' ')} at {r.time:.2f} s" for r in events)
        verdict = "ok" if res.ok else "**NOT OK**"
        out.append(f"- **{name}**: {verdict}" + (f" ({when})" if when else "")
                   + ("; no warnings." if not res.warnings else "; warnings:"))
        out += [f"  - {'**' + w.kind + '**' if w.fatal else w.kind}: {w.message}"
                for w in res.warnings]
    return out + [""]


def build_report(all_runs: Sequence[CaseRuns], figures: Mapping[int | str, Any],
                 command: str = "erectctl compare",
                 studies: Mapping[str, object] | None = None) -> str:
    """The Markdown text of ``reports/paper_comparison.md``.

    Parameters
    ----------
    all_runs : sequence of CaseRuns
    figures : dict
        case -> {figure name -> path relative to the report}; the key
        ``"energy_flow"`` (if present) -> the energy-flow figure.
    command : str
        The command that generated it (quoted in the header).
    studies : dict, optional
        ``{"energy": EnergyAudit, "collision": CollisionStudy, "network":
        NetworkStudy, "sampled": SampledStudy, "antiwindup": AntiWindupStudy,
        "assumptions": list}`` (:mod:`erectctl.reports.studies`;
        :func:`erectctl.reports.assumptions.assumption_study`, whose figures
        are ``figures["assumptions"]``, {campaign name: path});
        each present one adds its section (and the collision and network
        studies their claims).

    Returns
    -------
    str
    """
    studies = {} if studies is None else studies
    g, pg = Gains(), PIDGains()
    dist = all_runs[0].params.disturbance
    engines = sorted({runs.engine for runs in all_runs})
    out = [
        "# Comparison with Zhu et al. (2022), Section 4",
        "",
        f"Generated by `{command}` (erectctl {__version__}); do not edit by hand. "
        "Every number below is computed from the runs; the paper's values are quoted "
        "from its Tables 2-5.",
        "",
        "## Set-up",
        "",
        "- Plant: `erectctl.Parameters()` (Table 1 plus the values of docs/model.md), "
        f"disturbance d(t) = {dist.amplitude:g} sin({dist.omega:g} t) N m.",
        "- Controllers: the paper's gains (k1 = k2 = "
        f"{g.k1:g}, k3 = k4 = {g.k3:g}, k_r = {g.k_r:g}, beta = {g.beta:g}, Gamma = "
        f"{g.gamma:g} I, b_j = {g.nn_width:g}; k_s = {g.k_s:g}, which the paper does not "
        f"give; RFC-TAS with k_r = beta = 0; PID-CC k_P = {pg.kP:g}, k_I = {pg.kI:g}, "
        f"k_D = {pg.kD:g}, k_C = {pg.kC:g}), in the normalisation of "
        "`erectctl.controllers`; the model-based controllers use the nominal model "
        "`erectctl.nominal_parameters()` (the stated parameter errors of "
        "`erectctl.controllers.nominal`, no seal friction); the trajectory is planned "
        "with that nominal model.",
        f"- Hydraulic circuit: `fluid.circuit = {all_runs[0].params.fluid.circuit!r}` (charge "
        "circuit with check valves, spring-centred shuttle, relief and anti-cavitation "
        "valves; docs/model.md Section 4); the flow law of Eqs. 46-49 uses our chamber "
        "weights for that circuit (docs/model.md Section 9, not the paper's).",
        f"- Collision compensation `{g.collision.value}` (our reading of the paper's F_0N, "
        f"see the collision section); smoothed sign(z2) of width eps_sign = {g.eps_sign:g} "
        "rad/s.",
        f"- Simulation: `erectctl.simulate(..., engine={engines[0]!r})` with its default "
        f"solver and rtol, from rest to "
        f"{SETTLE:g} s after the reference ends, sampled every {1e3 * DT_OUT:g} ms; "
        "M_e, mu, sigma of Eqs. 69-71 over all samples.",
        "- Units: the paper's tables give none. We report the tracking error theta - x1d "
        "in **degrees** and the synchronisation error x_p1 - x_p2 in **millimetres**, and "
        "read the paper's numbers in the same units.",
        "",
    ]
    for runs in all_runs:
        case = runs.case
        out += [f"## Case {case}", ""]
        for kind in ("tracking", "sync"):
            title = "Tracking" if kind == "tracking" else "Synchronisation"
            out += [f"### {title} (paper Table {PAPER_TABLE_NUMBERS[(case, kind)]}), "
                    f"{ERROR_LABELS[kind]} [{ERROR_UNITS[kind]}]", "", _md_table(runs, kind), ""]
        for name in FIGURE_NAMES:
            path = figures.get(case, {}).get(name)
            if path is None:
                continue
            caption = _FIGURE_CAPTIONS[name] + paper_figure_ref(case, name)
            out += [f"![Case {case}: {name}]({pathlib.PurePath(path).as_posix()})", "",
                    f"*Case {case}. {caption}*", ""]
        out += _diagnostics_section(runs)
    if "energy" in studies:
        out += energy_lines(studies["energy"], figures.get("energy_flow"))
    if "collision" in studies:
        out += collision_lines(studies["collision"])
    if "network" in studies:
        out += network_lines(studies["network"])
    if "sampled" in studies:
        out += sampled_lines(studies["sampled"], all_runs)
    if "antiwindup" in studies:
        out += antiwindup_lines(studies["antiwindup"])
    if "assumptions" in studies:
        out += assumption_lines(studies["assumptions"], figures.get("assumptions", {}))
    out += ["## Checks of the paper's claims", "",
            "Definitions (fixed before the runs): event instants as in "
            "`erectctl.reports.event_times`; transient ratio = largest |theta - x1d| within "
            f"+-{TRANSIENT_WINDOW:g} s of the event / median |theta - x1d| outside the windows "
            f"of both events, visible if >= {TRANSIENT_FACTOR:g}; network fit = correlation "
            f"coefficient of the network's thrust with the lumped uncertainty over "
            f"{NN_SKIP:g} s <= t <= t_end, following if >= {NN_CORRELATION_MIN:g}.", "",
            "| case | claim | verdict | numbers |", "|---|---|---|---|"]
    n_pass = n_all = 0
    claims = [c for runs in all_runs for c in check_claims(runs)]
    if "collision" in studies and "network" in studies:
        claims += study_claims(studies["collision"], studies["network"])
        claims.sort(key=lambda c: c.case)
    for claim in claims:
        n_all += 1
        n_pass += claim.passed
        out.append(f"| {claim.case} | {claim.statement} | **{claim.verdict}** | "
                   f"{claim.evidence} |")
    out += ["", f"{n_pass} of {n_all} checks pass.", "",
            "## Discussion", "",
            "Measured facts on where our runs differ from the paper and why. The "
            "parameters the paper does not give (geometry, second stage, contacts, twist, "
            "seal friction, valves, trajectory) are ours (docs/model.md), as are the "
            "nominal model's errors and the reading of the gains, so absolute values are "
            "not expected to match; the orderings and the mechanisms are what we compare.",
            ""]
    for case, items in discussion(all_runs).items():
        out += [f"### Case {case}", ""] + [f"- {item}" for item in items] + [""]
    return "\n".join(out)


def write_comparison(out_dir: str | os.PathLike[str] = "reports", cases: Sequence[int] = (1, 2),
                     *, engine: str = "compiled", t_final: float | None = None,
                     progress: Callable[[str], None] | None = None,
                     command: str = "erectctl compare", runs: Sequence[CaseRuns] | None = None,
                     studies: bool = True,
                     assumptions: Sequence[Mapping[str, Any]] | None = None) -> pathlib.Path:
    """Run both cases, write the figures and ``paper_comparison.md``.

    Parameters
    ----------
    out_dir : path-like
        Report directory; figures go to ``out_dir/figures``.
    cases : sequence of int
    engine : {"compiled", "control"}
    t_final : float, optional
        Horizon [s] (default: the whole erection plus settling).
    progress : callable, optional
        Called with one line per run started/finished.
    command : str
        Quoted in the report's header.
    runs : sequence of CaseRuns, optional
        Runs already made (one per case, with the default plant); then
        ``cases``, ``engine``, ``t_final`` and ``progress`` are not used (the
        studies still run their own extra runs).
    studies : bool
        Add the energy audit, the collision-compensation study, the network
        study, the sampled-data study and the anti-windup study
        (:mod:`erectctl.reports.studies`; about 75 more runs).
    assumptions : sequence of dict, optional
        The assumption campaigns (entries of
        :func:`erectctl.reports.assumptions.assumption_study`: name, spec,
        folder, state); their section "What our assumptions decide" and
        figures are added (``erectctl compare`` finds them from
        ``campaigns/assumptions_*.toml``).

    Returns
    -------
    pathlib.Path
        The report written.

    Raises
    ------
    OutputError
        Before any run, if ``out_dir`` or one of the files cannot be written.
    OSError
        If writing fails; the old report and figures are then left as they were.

    Notes
    -----
    The report and all its figures are one :class:`erectctl._io.OutputSet`:
    nothing is replaced until every figure is drawn and the report
    rendered, and then all are replaced together (the report last).
    """
    out = pathlib.Path(out_dir)
    cases = [r.case for r in runs] if runs is not None else list(cases)
    names = [REPORT_NAME] + [f"{FIGURE_DIR}/{file}" for case in cases
                             for file in figure_files(case)]
    if studies:
        names.append(f"{FIGURE_DIR}/{ENERGY_FIGURE}")
    names += [f"{FIGURE_DIR}/{assumption_figure_name(e['name'])}" for e in assumptions or ()
              if e["state"] == "ok"]
    check_output_dir(out, names)
    fig_dir = out / FIGURE_DIR
    all_runs = list(runs) if runs is not None else [
        run_case(case, engine=engine, t_final=t_final, progress=progress) for case in cases]
    found = {}
    if studies:
        if progress is not None:
            progress("energy audit of every run")
        found["energy"] = energy_audit(all_runs)
        found["collision"] = collision_study(all_runs, progress=progress)
        found["network"] = network_study(all_runs, progress=progress)
        found["sampled"] = sampled_study(all_runs, progress=progress)
        found["antiwindup"] = antiwindup_study(all_runs, progress=progress)
    if assumptions is not None:
        found["assumptions"] = assumption_study(assumptions)
    with OutputSet(out) as output:
        figures: dict[int | str, Any] = {}
        for case_runs in all_runs:
            paths = write_figures(case_runs, fig_dir, output=output)
            figures[case_runs.case] = {name: p.relative_to(out) for name, p in paths.items()}
        key = (all_runs[0].case, "RISE-NN-TAS")
        if studies and key in found["energy"].balances:
            path = write_energy_figure(found["energy"].balances[key], fig_dir,
                                       title=f"Case {key[0]}: energy flow of {key[1]}",
                                       output=output)
            figures["energy_flow"] = path.relative_to(out)
        if "assumptions" in found:
            paths = write_assumption_figures(found["assumptions"], fig_dir, output=output)
            figures["assumptions"] = {k: p.relative_to(out) for k, p in paths.items()}
        path = output.write_text(REPORT_NAME, build_report(all_runs, figures, command=command,
                                                           studies=found))
    return path
