"""The comparison's study sections: the Markdown of each study of :mod:`.studies`.

Each study of :mod:`erectctl.reports.studies` is a frozen dataclass of
numbers (the energy audit, the collision compensation, the RBF network, the
sampled-data controllers, the anti-windup); the function of the same name
here turns it into the Markdown lines of its section of
``reports/paper_comparison.md``, the prose that depends on the numbers
computed from the dataclass.

Layer: reports.  Imports the controllers and model layers,
:mod:`erectctl.reports.studies` and :mod:`erectctl.reports.format`.
"""

import math
import pathlib

import numpy as np

from ..controllers.gains import Gains, PIDGains
from ..controllers.paper import paper_controller
from .format import hz, sig4
from .studies import COLLISION_LAMBDAS, DIVERGED_DEG, SENSOR_SETS

__all__ = ["energy_lines", "collision_lines", "network_lines", "sampled_lines",
           "antiwindup_lines", "BREAK_FACTOR"]


def energy_lines(audit, figure=None):
    """The energy-audit section (a table of every run, the figure, the ideal valve)."""
    out = ["## Energy audit", "",
           "`erectctl.analysis.power_balance` evaluates, at every sample of a run, the power "
           "each element of the plant delivers to the stored energy, from the very flow and "
           "force functions the plant integrates, and the rate of each stored energy "
           "(kinetic, gravity, twist springs, contact springs, oil compression). A flow Q "
           "at pressure P carries h(P) Q, h(P) = beta_e expm1(P/beta_e) (flow work plus "
           "the compression energy it carries). Passive: every element but the main pumps, "
           "the charge circuit, the tank and d(t) must have power <= 0 at every sample "
           "(within 1e-9 of the largest power there); balance: E(t) - E(0) against the "
           "integrated total power, relative to the pump work.", "",
           "| case | controller | pump work [kJ] | work of all sources [kJ] | passive elements "
           "| largest balance error [% of pump work] |", "|---|---|---|---|---|---|"]
    for (case, name), b in audit.balances.items():
        passive = ("all <= 0" if b.passive else
                   "violated: " + ", ".join(f"{k} {sig4(v)}" for k, v in b.violations.items()))
        out.append(f"| {case} | {name} | {b.pump_work * 1e-3:.1f} | {b.supplied * 1e-3:.1f} | "
                   f"{passive} | {100 * b.residual:.2g} |")
    n_ok = sum(b.passive and b.residual < 0.01 for b in audit.balances.values())
    out += ["", f"{n_ok} of {len(audit.balances)} runs are passive at every sample and close "
            f"the balance to < 1 % of the pump work.", ""]
    key = (1, "RISE-NN-TAS")
    if key in audit.balances:
        b = audit.balances[key]
        groups = {name: float(w[-1]) for name, w in b.grouped().items()}
        stored = float(b.energy[-1] - b.energy[0])
        out += ["Energy over the run of RISE-NN-TAS, case 1 [kJ] (positive: delivered to the "
                "stored energy):", "",
                "| " + " | ".join(list(groups) + ["stored energy E(end) - E(0)"]) + " |",
                "|" + "---|" * (len(groups) + 1),
                "| " + " | ".join(f"{v * 1e-3:.1f}" for v in groups.values())
                + f" | {stored * 1e-3:.1f} |", ""]
    if figure is not None:
        out += [f"![Energy flow]({pathlib.PurePath(figure).as_posix()})", "",
                "*Case 1, RISE-NN-TAS: cumulative work of each group of elements and the "
                "stored energy (top); work of each group over the run (bottom).*", ""]
    if audit.ideal is not None:
        share, peak, injected, pump = audit.ideal_facts()
        pc = audit.ideal_params.fluid.P_charge
        out += [f"For contrast, the same run on the paper's ideal three-way valve of Eq. 15 "
                f"(`fluid.circuit = \"ideal\"`, plant and nominal model): P_F1 is above "
                f"{1.05 * pc * 1e-6:.3g} MPa for {100 * share:.0f} % of the run (peak "
                f"{peak * 1e-6:.2f} MPa), and the valve, a flow source that feeds the rod side "
                f"whatever its pressure, delivers {injected * 1e-3:.1f} kJ while its chamber "
                f"is above the charge pressure (pump work {pump * 1e-3:.1f} kJ); the audit "
                f"flags it: " + ", ".join(f"{k} (largest power / largest |power| "
                                          f"{sig4(v)})" for k, v in audit.ideal.violations.items())
                + f"; balance error {100 * audit.ideal.residual:.2g} %.", ""]
    return out


def collision_lines(study):
    """The collision-compensation section: modes and the lambda sweep."""
    lam_d = study.default_lambda
    out = ["## Collision compensation", "",
           "Largest |theta - x1d| [deg] within +-1 s of lift-off (either first stage 1 mm off "
           "its retracted stop), of the stage change and of the in-position instant, with the "
           "collision compensation (`Gains.collision`) off; `paper`: our reading of the "
           "paper's F_0N term (end stop along the reference, identically zero because the "
           "reference ends at full stroke, and the retracted stop at the measured angle); "
           f"`events`: the stage-change pre-build of lambda = {lam_d:.3g} (derived: "
           "A2Z/(A1Z + A2Z), equal open-loop thrust errors before and after the switch) of the "
           "nominal stage stop's reaction and the in-position unloading -2 F_end at the "
           f"measured angle; `full`: both. Default: `{study.default_mode}`.", "",
           "| case | controller | mode | lift-off | stage change | in position | M_e [deg] | "
           "sync M_e [mm] |", "|---|---|---|---|---|---|---|---|"]
    for r in study.rows:
        if r.mode == "events" and r.lam != lam_d:
            continue
        out.append(f"| {r.case} | {r.controller} | {r.mode} | {sig4(r.lift_off)} | "
                   f"{sig4(r.stage_change)} | {sig4(r.in_position)} | {sig4(r.Me)} | "
                   f"{sig4(r.sync_Me)} |")
    reach = [f"case {r.case} {r.controller} {sig4(-r.end_reach * 1e6)} um short (first "
             f"stage {sig4(r.stage_seat * 1e6)} um into its stop at the end)"
             for r in study.rows if r.mode == study.default_mode and r.end_reach < 0.0
             and r.Me <= DIVERGED_DEG]
    if reach:
        out += ["", "In position the second stage of these runs never touches its end stop, "
                "at its closest: " + "; ".join(reach) + ". The reference ends at the nominal "
                "full stroke l_s + l_2 while the first stage sits pressed into its own stop, "
                "so the in-position unloading has nothing to act on and the in-position "
                "peaks are the tracking loop's."]
    runs = sorted({(r.case, r.controller) for r in study.rows})
    out += ["", "Sensitivity to lambda (mode `events`): stage-change peak [deg], and in "
            "brackets over the peak with the compensation off.", "",
            "| lambda | " + " | ".join(f"case {c} {n}" for c, n in runs) + " |",
            "|" + "---|" * (len(runs) + 1)]
    lams = sorted(set(COLLISION_LAMBDAS) | {lam_d})
    for lam in lams:
        cells = []
        for c, n in runs:
            try:
                r = study.row(c, n, "events", lam)
            except KeyError:
                cells.append("-")
                continue
            off = study.row(c, n, "off")
            cells.append(f"{sig4(r.stage_change)} ({r.stage_change / off.stage_change:.2f})")
        label = f"{lam:.3g}" + (" (derived)" if lam == lam_d else "")
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    best, ratios = study.best_lambda()
    if ratios:
        out += ["", "Over the runs that converge, the largest ratio is "
                + ", ".join(f"{ratios[lam]:.2f} at lambda = {lam:.3g}" for lam in sorted(ratios))
                + f": the best of the sweep is lambda = {best:.3g}"
                + (" (not the default: the default is derived, the sweep is a sensitivity)."
                   if best != lam_d else ", the derived default.")]
    out.append("")
    return out


def network_lines(study):
    """The network section: diagnostics, the design and the gain-matched comparison."""
    d = study.design
    g = Gains()
    errs = ", ".join(f"{n}: {v[1]:.3g}" for n, v in sorted(d.errors.items()))
    out = ["## The RBF network: diagnostic and gain-matched RISE", "",
           "Feature diagnostic along the references of both cases (every 5 ms, 2 s of "
           "settling included; `erectctl.analysis.diagnose`). With W_hat(0) = 0, "
           "d/dt (W_hat^T h) = Gamma |h|^2 z2 + W_hat^T h_dot: while h barely moves the "
           "network is one more integral of z2 with gain Gamma |h|^2, beside the RISE "
           "integral's (k_r + k_s) k2.", "",
           f"- {study.paper.summary()}.",
           f"- {study.designed.summary()}.", "",
           f"Designed centres (`erectctl.analysis.designed_network`, `erectctl simulate "
           f"--centres designed`): the paper's Section 3.3 procedure on the network input "
           f"scaled to [0, 1] along the references "
           f"(offset {np.round(d.network.offset, 4).tolist()}, "
           f"scale {np.round(d.network.scale, 4).tolist()}); K-means on it; the number of "
           f"neurons from the validation RMS error [rad/s^2] of a least-squares fit of the "
           f"lumped uncertainty Delta_d / Jbar0 of RISE-TAS runs (even/odd time blocks) - "
           f"{errs} - chosen n = {d.chosen} (smallest within 2 % of the best; the W = 0 "
           f"error is {d.target_rms:.3g}); b = {d.width:.3g} from the mean nearest-neighbour "
           f"spacing; Gamma = {d.gamma:.4g} so that its mean equivalent gain equals the paper "
           f"network's ({study.paper.gain_mean:.4g} 1/s^2).", "",
           f"Gain-matched RISE-TAS: k2 raised from {g.k2:g} to {study.matched_k2:.4g} 1/s, so "
           f"that (k_r + k_s) k2 = {(g.k_r + g.k_s) * study.matched_k2:.4g} 1/s^2 is the RISE "
           f"integral plus the network's mean equivalent gain; nothing else changes.", "",
           "| case | controller | M_e [deg] | mu [deg] | sigma [deg] | sync M_e [mm] | "
           "r(network, Delta_d) | r(network + RISE integral, Delta_d) |",
           "|---|---|---|---|---|---|---|---|"]
    for r in study.rows:
        rn = "-" if not math.isfinite(r.r_network) else f"{r.r_network:.3f}"
        out.append(f"| {r.case} | {r.label} | {sig4(r.tracking.Me)} | {sig4(r.tracking.mu)} | "
                   f"{sig4(r.tracking.sigma)} | {sig4(r.sync.Me)} | {rn} | "
                   f"{r.r_integral:.3f} |")
    out.append("")
    for case in sorted({r.case for r in study.rows}):
        a = study.row(case, "RISE-NN-TAS paper centres")
        b = study.row(case, "RISE-TAS gain-matched")
        dev = max(abs(getattr(a.tracking, k) / getattr(b.tracking, k) - 1.0)
                  for k in ("Me", "mu", "sigma"))
        dev_s = abs(a.sync.Me / b.sync.Me - 1.0)
        both = a.tracking.Me > DIVERGED_DEG and b.tracking.Me > DIVERGED_DEG
        text = (f"Case {case}: RISE-NN-TAS with the paper's centres and the gain-matched "
                f"RISE-TAS differ by at most {100 * dev:.2g} % in tracking M_e, mu, sigma and "
                f"{100 * dev_s:.2g} % in sync M_e")
        if both:
            text += (" - both lose the reference the same way: the divergence comes with the "
                     "integral gain winding up while the pumps saturate, not with the network.")
        elif dev < 0.01 and dev_s < 0.01:
            text += " - what the paper network adds to RISE-TAS is integral gain."
        else:
            text += "."
        d_row = study.row(case, "RISE-NN-TAS designed centres")
        better = [k for k in ("Me", "mu", "sigma")
                  if getattr(d_row.tracking, k) < getattr(b.tracking, k)]
        text += (f" The designed network against the gain-matched RISE-TAS: lower in "
                 f"{', '.join(better) if better else 'none'} of (M_e, mu, sigma) "
                 f"({sig4(d_row.tracking.Me)} vs {sig4(b.tracking.Me)}, "
                 f"{sig4(d_row.tracking.mu)} vs {sig4(b.tracking.mu)}, "
                 f"{sig4(d_row.tracking.sigma)} vs {sig4(b.tracking.sigma)} deg).")
        out += [f"- {text}"]
    corner = ((g.k_r + g.k_s) * study.matched_k2) / (g.k_r + g.k_s)
    out += ["", "What a function of the reference can learn here: the best least-squares fit "
            f"of the lumped uncertainty by the designed network leaves "
            f"{min(v[1] for v in d.errors.values()):.3g} of its {d.target_rms:.3g} rad/s^2 RMS "
            "on the validation time blocks (d(t) is a function of time, not of the reference, "
            "and the stage change is an event, not a smooth function of it), while the "
            f"matched integral of z2 follows slow signals up to about {corner:.3g} rad/s "
            "((k_r + k_s) k2 / (k_r + k_s)); the designed network's equivalent gain varies "
            f"along the run ({study.designed.gain_min:.4g} to {study.designed.gain_max:.4g} "
            "1/s^2), because a local neuron integrates only where its feature is large.", ""]
    return out


#: A sensor element "breaks" a controller when its tracking M_e is this many times the
#: ideal sampled loop's, or the run is not ok.
BREAK_FACTOR = 3.0


def _sampled_verdict(r):
    return "ok" if r.ok else "**NOT OK** (" + ", ".join(k.replace("_", " ")
                                                       for k in r.fatal) + ")"


def _sampled_tables(study, case, controllers):
    out = []
    times = study.sample_times
    for kind, unit in (("tracking", "deg"), ("sync", "mm")):
        title = "Tracking error theta - x1d" if kind == "tracking" else \
            "Synchronisation error x_p1 - x_p2"
        head = ["controller", "continuous M_e"] + [f"{hz(T)} {m}" for T in times
                                                  for m in ("M_e", "mu", "sigma")]
        out += [f"*Case {case}. {title} [{unit}], continuous and sampled "
                f"(realistic sensors, delay {study.delay_fraction:g} T).*", "",
                "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name in controllers:
            cells = [name, sig4(getattr(study.row(case, name, 0), f"{kind}_Me"))]
            for T in times:
                r = study.row(case, name, T)
                cells += [sig4(getattr(r, f"{kind}_{m}")) for m in ("Me", "mu", "sigma")]
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    verdicts = []
    for name in controllers:
        parts = [f"{hz(T)} {_sampled_verdict(study.row(case, name, T))}" for T in times]
        verdicts.append(f"{name}: " + ", ".join(parts))
    out += [f"Verdicts (run diagnostics), case {case}: " + "; ".join(verdicts) + ".", ""]
    return out


def _breaks_first(study, name):
    """(label, ratio or None) of the single sensor element that degrades ``name`` most on
    the decomposition case and rate, and the ideal sampled row."""
    case, T = study.decomposition_case, study.decomposition_time
    ideal = study.row(case, name, T, "ideal")
    worst, worst_key = None, (-1, -math.inf)
    for label in SENSOR_SETS[1:-1]:
        if label == "encoder + rate estimate":
            continue
        r = study.row(case, name, T, label)
        key = (0 if r.ok else 1, r.tracking_Me / ideal.tracking_Me)
        if key > worst_key:
            worst, worst_key = label, key
    return ideal, worst, worst_key


_ENCODER_COUNT = 2 * math.pi / 2 ** 17     # one count of the 17-bit encoder [rad]


def _sampled_intro(study):
    q = _ENCODER_COUNT
    return ["## Sampled-data control with realistic sensors", "",
            "The four controllers as digital controllers: `erectctl.simulate(..., "
            "sample_time=T, delay=tau, sensors=erectctl.realistic_sensors(seed="
            f"{study.seed}))` with zero-order hold, a computation delay tau = "
            f"{study.delay_fraction:g} T, the plant continuous in between (the same plant, "
            "nominal model, gains and horizon as the continuous runs above). "
            "`realistic_sensors()`: a 17-bit absolute encoder on theta "
            f"({q * 1e6:.1f} urad per count), no rate sensor (theta_dot is the encoder's "
            "difference through a 5 ms low-pass), pressure transducers of 40 MPa full scale "
            "on a 16-bit converter with 0.1 % FS noise, extension transducers of 1 um "
            "resolution and noise (docs/model.md, Section 14). The frequency report's "
            "Section 3b gives the same loops' discrete-time margins at rest.", ""]


def _decomposition_table(study, decomp):
    case0, T0 = study.decomposition_case, study.decomposition_time
    out = ["### What breaks first", "",
           f"Case {case0} at {hz(T0)}, delay {study.delay_fraction:g} T: the ideal sampled "
           "loop (exact readings and a rate sensor), each element of the realistic sensors "
           "alone, the encoder with the rate estimate, and all of them. Tracking M_e [deg] / "
           "sync M_e [mm]; a run that is not ok is marked.", ""]
    head = ["controller", "continuous"] + list(SENSOR_SETS)
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in decomp:
        c = study.row(case0, name, 0)
        cells = [name, f"{sig4(c.tracking_Me)} / {sig4(c.sync_Me)}"]
        for label in SENSOR_SETS:
            r = study.row(case0, name, T0, label)
            cells.append(f"{sig4(r.tracking_Me)} / {sig4(r.sync_Me)}"
                         + ("" if r.ok else " **not ok**"))
        out.append("| " + " | ".join(cells) + " |")
    return out + [""]


def _run_state(row):
    return (f"{sig4(row.tracking_Me)} deg" + ("" if row.ok else " and is not ok ("
            + ", ".join(k.replace("_", " ") for k in row.fatal) + ")"))


def _breaks_first_text(study, name):
    """What breaks ``name`` first on the decomposition case and rate, in one sentence."""
    case0, T0 = study.decomposition_case, study.decomposition_time
    c = study.row(case0, name, 0)
    ideal, worst, (bad, ratio) = _breaks_first(study, name)
    r = study.row(case0, name, T0, worst)
    both = study.row(case0, name, T0, "encoder + rate estimate")
    real = study.row(case0, name, T0, "realistic")
    text = (f"**{name}**: the hold and the delay alone take tracking M_e from "
            f"{sig4(c.tracking_Me)} to {sig4(ideal.tracking_Me)} deg. ")
    both_breaks = (not both.ok) or both.tracking_Me >= BREAK_FACTOR * ideal.tracking_Me
    if bad or ratio >= BREAK_FACTOR:
        text += f"What breaks first is the {worst}: alone it gives {_run_state(r)}."
    elif both_breaks:
        text += (f"No element alone raises it {BREAK_FACTOR:g}-fold (the largest, the "
                 f"{worst}: {sig4(r.tracking_Me)} deg); what breaks it is the encoder "
                 f"through the rate estimate: together they give {_run_state(both)}.")
    else:
        text += (f"No element alone nor the encoder with the rate estimate raises it "
                 f"{BREAK_FACTOR:g}-fold (the largest alone, the {worst}: "
                 f"{sig4(r.tracking_Me)} deg; the two together {sig4(both.tracking_Me)} "
                 "deg).")
    return text + f" All the sensors: {_run_state(real)}."


def _encoder_text(study, all_runs):
    """One encoder count per period against the reference rate and eps_sign."""
    gains = Gains()
    q, T0 = _ENCODER_COUNT, study.decomposition_time
    first = next(r for r in all_runs if r.case == study.decomposition_case)
    rate_max = max(float(np.max(np.abs(res.signals["dx1d"]))) for res in first.results.values())
    return (
        f"The numbers behind it: one encoder count per period is {q / T0:.3g} rad/s in the "
        f"rate estimate's raw difference, {q / T0 / rate_max:.3g} times the largest "
        f"reference rate ({rate_max:.3g} rad/s) and {q / T0 / gains.eps_sign:.3g} times the "
        f"width of the smoothed sign(z2) (eps_sign = {gains.eps_sign:g} rad/s); the 5 ms "
        "low-pass that averages it lags by 5 ms times the crossover frequency, which the "
        "frequency report's Section 3b puts into the margins.")


def _pid_text(study, all_runs):
    """How much sampling changes PID-CC's tracking M_e; "" without a PID-CC run."""
    pid = [runs.case for runs in all_runs if "PID-CC" in runs.results]
    if not pid:
        return ""
    ratios = [study.row(k, "PID-CC", T).tracking_Me / study.row(k, "PID-CC", 0).tracking_Me
              for k in pid for T in study.sample_times]
    text = (f"PID-CC weighs theta_dot by k_D = {PIDGains().kD:g} and acts on the angle "
            f"and the extensions: its sampled tracking M_e is {min(ratios):.4g} to "
            f"{max(ratios):.4g} times the continuous one")
    if max(abs(r - 1.0) for r in ratios) < 0.05:
        text += ", the hold, the delay and the sensors do not matter to it at these rates"
    return text + "."


def sampled_lines(study, all_runs):
    """The sampled-data section: the tables at each rate, the decomposition and the text."""
    out = _sampled_intro(study)
    for runs in all_runs:
        names = [n for n in runs.results]
        out += [f"### Case {runs.case}", ""] + _sampled_tables(study, runs.case, names)
    decomp = [n for n in ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")
              if any(r.controller == n and r.sensors == "ideal" for r in study.rows)]
    if not decomp:
        return out
    out += _decomposition_table(study, decomp)
    items = [_breaks_first_text(study, name) for name in decomp]
    items.append(_encoder_text(study, all_runs))
    blind = [n for n in decomp
             if not {"xp1", "xp2"} & set(paper_controller(n).measurements)]
    if blind:
        items.append(f"{', '.join(blind)} read no extension transducer (their "
                     "`measurements`), so their 'extensions' column is the ideal one.")
    pid = _pid_text(study, all_runs)
    if pid:
        items.append(pid)
    out += [f"- {item}" for item in items] + [""]
    return out


def _antiwindup_verdict(off, on):
    """One sentence on what the anti-windup changes in one (case, controller)."""
    def fatal(row):
        return ", ".join(k.replace("_", " ") for k in row.fatal) or "not ok"

    head = f"**{on.controller}**, case {on.case}: "
    numbers = (f"tracking M_e {sig4(off.tracking_Me)} -> {sig4(on.tracking_Me)} deg, sync M_e "
               f"{sig4(off.sync_Me)} -> {sig4(on.sync_Me)} mm, pump saturated "
               f"{sig4(off.saturation_s)} -> {sig4(on.saturation_s)} s")
    if not off.ok and on.ok:
        return head + f"the paper's law loses the run ({fatal(off)}); with the freeze it is " \
            f"ok ({numbers})."
    if off.ok and not on.ok:
        return head + f"the freeze loses a run the paper's law keeps ({fatal(on)}; {numbers})."
    if not off.ok:
        return head + f"not ok with or without the freeze ({fatal(off)} / {fatal(on)}; " \
            f"{numbers})."
    ratio = on.tracking_Me / off.tracking_Me if off.tracking_Me > 0 else math.nan
    if not math.isfinite(ratio):
        change = "changes"
    elif ratio > 1.05:
        change = f"raises the tracking M_e {ratio:.3g}-fold"
    elif ratio < 1 / 1.05:
        change = f"lowers the tracking M_e {1 / ratio:.3g}-fold"
    else:
        change = "leaves the tracking M_e within 5 %"
    return head + f"ok either way; the freeze {change} ({numbers})."


def antiwindup_lines(study):
    """The anti-windup section: the off/on table and one computed sentence per run pair."""
    out = ["## Anti-windup (ours, not the paper's)", "",
           "The paper's law has no anti-windup, and every table above is without it. "
           f"`Gains(anti_windup={study.mode!r})` (docs/model.md Section 9, "
           "`erectctl.controllers.rise.anti_windup_factor`): while the larger pump command "
           f"is beyond the nominal u_max = {study.u_max:g} V (smoothly, over u_max +- "
           f"{study.width:g} V), the RISE integral and the network weights stop integrating "
           "in the direction that winds them up. 'off' is the comparison run above; the "
           "other row is the same run with the option. Pump saturated: the longer of the "
           "two pumps' `pump_saturated` warnings; largest |u|: the largest command they "
           "report.", "",
           "| case | controller | anti-windup | tracking M_e [deg] | sync M_e [mm] | "
           "pump saturated [s] | largest \\|u\\| [V] | ok |",
           "|---|---|---|---|---|---|---|---|"]
    for r in study.rows:
        ok = "yes" if r.ok else "**no** (" + ", ".join(r.fatal) + ")"
        out.append(f"| {r.case} | {r.controller} | {r.anti_windup} | {sig4(r.tracking_Me)} | "
                   f"{sig4(r.sync_Me)} | {sig4(r.saturation_s)} | {sig4(r.u_peak)} | {ok} |")
    out.append("")
    pairs = [(r, study.row(r.case, r.controller, study.mode)) for r in study.rows
             if r.anti_windup != study.mode]
    items = [_antiwindup_verdict(off, on) for off, on in pairs]
    kept = [(off, on) for off, on in pairs if off.ok and on.ok]
    worse = [(off, on) for off, on in kept if on.tracking_Me > 1.05 * off.tracking_Me]
    if kept:
        text = (f"Where the paper's law keeps the run ({len(kept)} of {len(pairs)}), the "
                f"freeze raises the tracking M_e by more than 5 % in {len(worse)}")
        if worse:
            off, on = max(worse, key=lambda p: p[1].tracking_Me / p[0].tracking_Me)
            text += (f" (most: {off.controller} case {off.case}, "
                     f"{on.tracking_Me / off.tracking_Me:.3g}-fold)")
        items.append(text + ("; the option is a trade, not a free improvement."
                             if worse else "."))
    out += [f"- {item}" for item in items] + [""]
    return out
