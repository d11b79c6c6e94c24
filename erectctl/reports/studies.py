"""The studies of the comparison report beyond the paper's tables.

* :func:`energy_audit`: the power audit of every comparison run
  (:func:`erectctl.analysis.power_balance`) and one run of the paper's ideal
  three-way valve of Eq. 15 for contrast;
* :func:`collision_study`: the collision compensation switched off, in our
  reading of the paper, at the events, and both, with the stage pre-build's
  lambda swept, for RISE-TAS and RISE-NN-TAS: the largest tracking error
  within +-:data:`~erectctl.reports.runs.TRANSIENT_WINDOW` of lift-off, the
  stage change and the in-position instant;
* :func:`network_study`: the feature diagnostic of the paper's and the
  designed network, and RISE-TAS with its integral gain matched to the
  network's mean equivalent gain beside RISE-NN-TAS with both networks;
* :func:`sampled_study`: the four controllers as digital controllers at
  :data:`~erectctl.reports.frequency.SAMPLE_TIMES` (1 kHz, 500 Hz) with a
  computation delay of :data:`~erectctl.reports.frequency.DELAY_FRACTION`
  T and :func:`erectctl.realistic_sensors`, and, for the controllers that
  allocate thrust, the sensors added one at a time (which breaks first);
* :func:`antiwindup_study`: RISE-NN-TAS and RISE-TAS with the anti-windup
  option (ours, not the paper's: ``Gains(anti_windup="freeze")``) beside
  the comparison runs, which are the paper's law without it.

Layer: reports.  Imports the analysis and simulation layers.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..analysis.energy import NOT_PASSIVE, PASSIVE, power_balance
from ..analysis.network import designed_network, diagnose, gain_matched_gains
from ..controllers.compensation import derived_stage_lambda
from ..controllers.gains import Gains
from ..controllers.nn import paper_network
from ..model.sensors import Sensors, realistic_sensors
from ..simulation import simulate
from .sampled_margins import DELAY_FRACTION, SAMPLE_TIMES
from .runs import (NN_SKIP, TRANSIENT_WINDOW, correlation, event_times, lumped_uncertainty,
                   rise_integral_thrust)

__all__ = ["EnergyAudit", "energy_audit", "CollisionRow", "CollisionStudy", "collision_study",
           "NetworkRow", "NetworkStudy", "network_study", "COLLISION_LAMBDAS",
           "COLLISION_CONTROLLERS", "DIVERGED_DEG", "diverged", "end_stop_reach", "NETWORK_LABELS",
           "SampledRow", "SampledStudy", "sampled_study", "sensor_set", "SENSOR_SETS",
           "DECOMPOSITION_CONTROLLERS", "AntiWindupRow", "AntiWindupStudy", "antiwindup_study",
           "ANTIWINDUP_CONTROLLERS"]

#: lambda of the stage pre-build swept by :func:`collision_study` (the default's among them).
COLLISION_LAMBDAS = (0.05, 0.1, 0.25, 0.5)
#: Controllers of the collision study (the ones the paper credits with the compensation).
COLLISION_CONTROLLERS = ("RISE-TAS", "RISE-NN-TAS")
#: Tracking M_e above which a run of a model-based controller counts as diverged [deg].
DIVERGED_DEG = 1.0


def diverged(result):
    """Whether a model-based run lost the reference (tracking M_e > :data:`DIVERGED_DEG`)."""
    return result.controller != "PID-CC" and result.tracking.Me > DIVERGED_DEG


# ---------------------------------------------------------------------------
# Energy audit
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class EnergyAudit:
    """Power audits of the comparison runs.

    Attributes
    ----------
    balances : dict
        (case, controller) -> :class:`~erectctl.analysis.energy.PowerBalance`.
    ideal : PowerBalance or None
        RISE-NN-TAS, case 1, on the paper's ideal valve (plant and nominal
        circuit "ideal").
    ideal_result : SimulationResult or None
    ideal_params : Parameters or None
    """

    balances: dict
    ideal: object
    ideal_result: object
    ideal_params: object

    def ideal_facts(self):
        """Facts of the ideal-valve run: (share of the time P_F1 > 1.05 P_charge, peak P_F
        [Pa], work the Eq. 15 valve delivers while its chamber is above P_charge [J],
        pump work [J])."""
        r, b, p = self.ideal_result, self.ideal, self.ideal_params
        pc = p.fluid.P_charge
        share = float(np.mean(r.signals["P_F1"] > 1.05 * pc))
        peak = float(max(r.signals["P_F1"].max(), r.signals["P_F2"].max()))
        injected = sum(b.positive_work(n) for n in NOT_PASSIVE)
        return share, peak, injected, b.pump_work


def energy_audit(all_runs, ideal=True):
    """The power audit of every run of ``all_runs`` and, optionally, the ideal-valve run.

    Parameters
    ----------
    all_runs : sequence of CaseRuns
    ideal : bool
        Also run RISE-NN-TAS on case 1 with the paper's Eq. 15 valve.

    Returns
    -------
    EnergyAudit
    """
    balances = {}
    for runs in all_runs:
        for name, r in runs.results.items():
            balances[(runs.case, name)] = power_balance(r, runs.params)
    b_ideal = r_ideal = p_ideal = None
    if ideal and all_runs:
        runs = all_runs[0]
        p_ideal = runs.params.replace(fluid={"circuit": "ideal"})
        nominal = runs.nominal.replace(fluid={"circuit": "ideal"})
        r_ideal = simulate("RISE-NN-TAS", 1, engine="compiled", params=p_ideal, nominal=nominal,
                           t_final=runs.results[next(iter(runs.results))].t[-1])
        b_ideal = power_balance(r_ideal, p_ideal, check=PASSIVE)
    return EnergyAudit(balances=balances, ideal=b_ideal, ideal_result=r_ideal,
                       ideal_params=p_ideal)


# ---------------------------------------------------------------------------
# Collision compensation
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class CollisionRow:
    """Peaks of one run of the collision study [deg]; NaN if the event is not reached."""

    case: int
    controller: str
    mode: str
    lam: float
    lift_off: float
    stage_change: float
    in_position: float
    Me: float
    mu: float
    sync_Me: float
    end_reach: float
    stage_seat: float


def end_stop_reach(result, params):
    """Largest q - stroke2 of either cylinder over a run [m] (< 0: the end stop is never
    touched), q = x_pk - s_k the second stage's extension."""
    s = result.signals
    stroke2 = params.cylinder.stroke2
    return max(float(np.max(s["xp1"] - s["s1"])), float(np.max(s["xp2"] - s["s2"]))) - stroke2


@dataclass(frozen=True, eq=False)
class CollisionStudy:
    """Rows of :func:`collision_study` and the default they were run against."""

    rows: list
    default_mode: str
    default_lambda: float

    def row(self, case, controller, mode, lam=None):
        """The row of (case, controller, mode[, lam]) (lam ignored for off/paper)."""
        for r in self.rows:
            if (r.case, r.controller, r.mode) == (case, controller, mode) and (
                    lam is None or mode in ("off", "paper") or r.lam == lam):
                return r
        raise KeyError((case, controller, mode, lam))

    def best_lambda(self):
        """The lambda of the sweep (mode "events") with the lowest largest ratio of the
        stage-change peak to the uncompensated one over the runs that converge, and that
        largest ratio per lambda ({lam: ratio})."""
        ratios = {}
        for lam in sorted({r.lam for r in self.rows if r.mode == "events"}):
            worst = -math.inf
            for r in self.rows:
                if r.mode != "events" or r.lam != lam or r.Me > DIVERGED_DEG:
                    continue
                off = self.row(r.case, r.controller, "off")
                if off.Me > DIVERGED_DEG:
                    continue
                worst = max(worst, r.stage_change / off.stage_change)
            if math.isfinite(worst):
                ratios[lam] = worst
        best = min(ratios, key=ratios.get) if ratios else math.nan
        return best, ratios


def _event_peaks(result, params):
    ev = event_times(result, params)
    e = np.abs(np.degrees(result.signals["tracking_error"]))
    t = result.t
    s1, s2 = result.signals["s1"], result.signals["s2"]
    lifted = np.flatnonzero((s1 > 1e-3) | (s2 > 1e-3))
    t_lift = float(t[lifted[0]]) if lifted.size else math.nan
    out = []
    for tc in (t_lift, ev.stage_change, ev.in_position):
        m = np.abs(t - tc) <= TRANSIENT_WINDOW if math.isfinite(tc) else np.zeros(t.shape, bool)
        out.append(float(e[m].max()) if m.any() else math.nan)
    return out


def collision_study(all_runs, controllers=COLLISION_CONTROLLERS, lambdas=COLLISION_LAMBDAS,
                    progress=None):
    """The collision compensation on and off for ``controllers`` on the cases of ``all_runs``.

    Modes off and paper, and events and full with the default lambda
    (:class:`Gains`), plus mode events at every lambda of ``lambdas`` (the
    sensitivity).  The comparison runs themselves (default gains) are reused.

    Returns
    -------
    CollisionStudy
    """
    default = Gains()
    rows = []
    lam_d = math.nan
    for runs in all_runs:
        lam_d = derived_stage_lambda(runs.nominal)
        for name in controllers:
            if name not in runs.results:
                continue
            settings = [("off", None), ("paper", None), ("full", None), ("events", None)]
            settings += [("events", lam) for lam in lambdas if lam != lam_d]
            for mode, lam in settings:
                g = dataclasses.replace(default, collision=mode, stage_lambda=lam)
                if g == default:
                    r = runs.results[name]
                else:
                    if progress is not None:
                        progress(f"collision study, case {runs.case}: {name}, {mode}"
                                 + ("" if lam is None else f", lambda {lam:g}"))
                    r = simulate(name, runs.case, engine=runs.engine, params=runs.params,
                                 nominal=runs.nominal, gains=g,
                                 t_final=runs.results[name].t[-1])
                lo, sc, ip = _event_peaks(r, runs.params)
                rows.append(CollisionRow(case=runs.case, controller=name, mode=mode,
                                         lam=lam_d if lam is None else lam,
                                         lift_off=lo, stage_change=sc, in_position=ip,
                                         Me=r.tracking.Me, mu=r.tracking.mu,
                                         sync_Me=r.sync.Me,
                                         end_reach=end_stop_reach(r, runs.params),
                                         stage_seat=max(
                                             float(r.signals["s1"][-1]),
                                             float(r.signals["s2"][-1]))
                                         - runs.params.cylinder.stroke1))
    return CollisionStudy(rows=rows, default_mode=default.collision.value,
                          default_lambda=lam_d)


# ---------------------------------------------------------------------------
# The RBF network: diagnostic and gain-matched RISE
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class NetworkRow:
    """One run of the network study."""

    case: int
    label: str
    tracking: object
    sync: object
    r_network: float
    r_integral: float


@dataclass(frozen=True, eq=False)
class NetworkStudy:
    """Diagnostics, design and runs of :func:`network_study`.

    Attributes
    ----------
    paper, designed : NetworkDiagnostic
    design : NetworkDesign
    matched_k2 : float
        k2 of the gain-matched RISE-TAS [1/s] (the paper network's mean gain;
        the designed network's Gamma gives the same mean by construction).
    rows : list of NetworkRow
    """

    paper: object
    designed: object
    design: object
    matched_k2: float
    rows: list

    def row(self, case, label):
        for r in self.rows:
            if (r.case, r.label) == (case, label):
                return r
        raise KeyError((case, label))


#: Labels of the runs of :func:`network_study`, in table order.
NETWORK_LABELS = ("RISE-TAS", "RISE-TAS gain-matched", "RISE-NN-TAS paper centres",
                  "RISE-NN-TAS designed centres")


def _correlations(result, params, nominal):
    """(r(network thrust, Delta_d), r(network + RISE integral thrust, Delta_d)) over
    NN_SKIP <= t <= t_end."""
    actual = lumped_uncertainty(result, params, nominal)
    rise = rise_integral_thrust(result, params, nominal)
    m = (result.t >= NN_SKIP) & (result.t <= result.t_end)
    nn = result.signals["nn_thrust"]
    r_nn = correlation(actual[m], nn[m]) if np.any(nn[m] != 0.0) else math.nan
    return r_nn, correlation(actual[m], nn[m] + rise[m])


def network_study(all_runs, progress=None):
    """Diagnose the paper's and the designed network; run the gain-matched comparison.

    The comparison runs supply RISE-TAS and RISE-NN-TAS with the paper's
    centres; this adds RISE-TAS with k2 matched to the paper network's mean
    equivalent gain (:func:`erectctl.analysis.gain_matched_gains`) and
    RISE-NN-TAS with the designed centres (:func:`erectctl.analysis.designed_network`,
    Gamma matched on the same mean gain), on every case.

    Returns
    -------
    NetworkStudy
    """
    first = all_runs[0]
    params, nominal = first.params, first.nominal
    base = Gains()
    d_paper = diagnose(paper_network(), gains=base, params=params, nominal=nominal)
    if progress is not None:
        progress("network study: designing the hidden layer (two RISE-TAS runs)")
    design = designed_network(params=params, nominal=nominal, gains=base)
    d_design = diagnose(design.network, gains=design.gains(base), params=params,
                        nominal=nominal)
    matched = gain_matched_gains(paper_network(), base, params=params, nominal=nominal)
    rows = []
    for runs in all_runs:
        horizon = next(iter(runs.results.values())).t[-1]
        runs_of = {}
        for label, name, kw in (
                ("RISE-TAS", "RISE-TAS", None),
                ("RISE-TAS gain-matched", "RISE-TAS", dict(gains=matched)),
                ("RISE-NN-TAS paper centres", "RISE-NN-TAS", None),
                ("RISE-NN-TAS designed centres", "RISE-NN-TAS",
                 dict(gains=design.gains(base), centres=design.network))):
            if kw is None and name in runs.results:
                r = runs.results[name]
            else:
                if progress is not None:
                    progress(f"network study, case {runs.case}: {label}")
                r = simulate(name, runs.case, engine=runs.engine, params=runs.params,
                             nominal=runs.nominal, t_final=horizon, **(kw or {}))
            runs_of[label] = r
            r_nn, r_int = _correlations(r, runs.params, runs.nominal)
            rows.append(NetworkRow(case=runs.case, label=label, tracking=r.tracking,
                                   sync=r.sync, r_network=r_nn, r_integral=r_int))
    return NetworkStudy(paper=d_paper, designed=d_design, design=design,
                        matched_k2=matched.k2, rows=rows)


# ---------------------------------------------------------------------------
# Sampled-data control with realistic sensors
# ---------------------------------------------------------------------------

#: The sensor sets of the decomposition, each one element of
#: :func:`erectctl.realistic_sensors` alone (in this order), then all of them.
SENSOR_SETS = ("ideal", "encoder", "rate estimate", "encoder + rate estimate", "pressures",
               "extensions", "realistic")
#: Controllers of the decomposition (the ones with a thrust law that reads theta_dot).
DECOMPOSITION_CONTROLLERS = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS")


def sensor_set(label, seed=0):
    """One sensor set of :data:`SENSOR_SETS`, built from :func:`erectctl.realistic_sensors`.

    Parameters
    ----------
    label : str
        ``"ideal"`` (exact readings and a rate sensor), ``"encoder"`` (the
        17-bit encoder on theta, a rate sensor), ``"rate estimate"`` (exact
        theta, no rate sensor: theta_dot from the filtered difference),
        ``"encoder + rate estimate"``, ``"pressures"`` (the four pressure
        transducers alone), ``"extensions"`` (the two extension transducers
        alone) or ``"realistic"`` (all of them).
    seed : int
        Seed of the noise.

    Returns
    -------
    Sensors
    """
    real = realistic_sensors(seed)
    parts = {
        "ideal": {},
        "encoder": dict(theta=real.theta),
        "rate estimate": dict(theta_dot=None, rate_filter=real.rate_filter),
        "encoder + rate estimate": dict(theta=real.theta, theta_dot=None,
                                        rate_filter=real.rate_filter),
        "pressures": {k: getattr(real, k) for k in ("P_Z1", "P_F1", "P_Z2", "P_F2")},
        "extensions": dict(xp1=real.xp1, xp2=real.xp2),
    }
    if label == "realistic":
        return real
    if label not in parts:
        raise ValueError(f"unknown sensor set {label!r}; choose from {', '.join(SENSOR_SETS)}")
    return Sensors(seed=seed, **parts[label])


@dataclass(frozen=True)
class SampledRow:
    """One sampled run: its set-up, metrics ([deg] and [mm]) and verdict."""

    case: int
    controller: str
    sample_time: float
    delay: float
    sensors: str
    tracking_Me: float
    tracking_mu: float
    tracking_sigma: float
    sync_Me: float
    sync_mu: float
    sync_sigma: float
    ok: bool
    fatal: tuple
    warnings: tuple


@dataclass(frozen=True, eq=False)
class SampledStudy:
    """Rows of :func:`sampled_study`; ``continuous`` holds the comparison runs' rows
    (``sample_time`` = 0) for reference."""

    rows: list
    continuous: list
    sample_times: tuple
    delay_fraction: float
    seed: int
    decomposition_case: int
    decomposition_time: float

    def row(self, case, controller, sample_time, sensors="realistic"):
        """The row of (case, controller, sample_time, sensors); sample_time 0: continuous."""
        pool = self.continuous if sample_time == 0 else self.rows
        for r in pool:
            if (r.case, r.controller, r.sample_time) == (case, controller, sample_time) and (
                    sample_time == 0 or r.sensors == sensors):
                return r
        raise KeyError((case, controller, sample_time, sensors))


def _sampled_row(res, case, T, tau, label):
    fatal = tuple(w.kind for w in res.warnings if w.fatal)
    return SampledRow(case=case, controller=res.controller, sample_time=T, delay=tau,
                      sensors=label, tracking_Me=res.tracking.Me, tracking_mu=res.tracking.mu,
                      tracking_sigma=res.tracking.sigma, sync_Me=res.sync.Me,
                      sync_mu=res.sync.mu, sync_sigma=res.sync.sigma, ok=res.ok, fatal=fatal,
                      warnings=tuple(w.kind for w in res.warnings))


def sampled_study(all_runs, sample_times=SAMPLE_TIMES, *, delay_fraction=DELAY_FRACTION, seed=0,
                  decomposition=True, progress=None):
    """The comparison's controllers as digital controllers with realistic sensors.

    Every controller of every case of ``all_runs`` runs at each sample time
    T of ``sample_times`` with zero-order hold, a computation delay
    ``delay_fraction`` T and :func:`erectctl.realistic_sensors` (``seed``);
    then, on the first case at the first T, each of
    :data:`DECOMPOSITION_CONTROLLERS` with every set of :data:`SENSOR_SETS`
    (one realistic element at a time), which shows what breaks first.

    Parameters
    ----------
    all_runs : sequence of CaseRuns
        The continuous comparison runs (plant, nominal model, gains, engine
        and horizon are taken from them).
    sample_times : sequence of float
        Sample times T [s], each > 0.
    delay_fraction : float
        Computation delay as a fraction of T [-], in [0, 1].
    seed : int
        Seed of the sensors' noise.
    decomposition : bool
        Add the one-sensor-at-a-time runs.
    progress : callable, optional
        Called with one line per run started.

    Returns
    -------
    SampledStudy
    """
    times = tuple(float(T) for T in sample_times)
    if not times or any(not (T > 0 and math.isfinite(T)) for T in times):
        raise ValueError(f"sample_times must be finite and > 0 [s], got {sample_times!r}")
    if not 0.0 <= float(delay_fraction) <= 1.0:
        raise ValueError(f"delay_fraction must be in [0, 1], got {delay_fraction!r}")
    rows, continuous = [], []

    def run(runs, name, T, label):
        if progress is not None:
            progress(f"sampled study, case {runs.case}: {name} at {1 / T:g} Hz, "
                     f"{label} sensors")
        res = simulate(name, runs.case, engine="compiled", params=runs.params,
                       nominal=runs.nominal, gains=runs.gains, t_final=runs.results[name].t[-1],
                       sample_time=T, delay=delay_fraction * T,
                       sensors=sensor_set(label, seed))
        rows.append(_sampled_row(res, runs.case, T, delay_fraction * T, label))

    for runs in all_runs:
        for name, res in runs.results.items():
            continuous.append(_sampled_row(res, runs.case, 0.0, 0.0, "ideal"))
            for T in times:
                run(runs, name, T, "realistic")
    first = all_runs[0] if all_runs else None
    if decomposition and first is not None:
        for name in DECOMPOSITION_CONTROLLERS:
            if name in first.results:
                for label in SENSOR_SETS[:-1]:
                    run(first, name, times[0], label)
    return SampledStudy(rows=rows, continuous=continuous, sample_times=times,
                        delay_fraction=float(delay_fraction), seed=int(seed),
                        decomposition_case=first.case if first is not None else 0,
                        decomposition_time=times[0])


# ---------------------------------------------------------------------------
# Anti-windup (ours, not the paper's)
# ---------------------------------------------------------------------------

#: Controllers of the anti-windup study (the ones with the network or the RISE integral
#: that the saturated stage change winds up).
ANTIWINDUP_CONTROLLERS = ("RISE-NN-TAS", "RISE-TAS")


@dataclass(frozen=True)
class AntiWindupRow:
    """One run of :func:`antiwindup_study`.

    Attributes
    ----------
    case : int
    controller : str
    anti_windup : str
        ``"off"`` (the comparison run, the paper's law) or the mode of the option.
    tracking_Me : float
        Tracking M_e [deg].
    sync_Me : float
        Synchronisation M_e [mm].
    ok : bool
        No fatal warning.
    fatal : tuple of str
        Kinds of the fatal warnings.
    saturation_s : float
        Time with a pump saturated [s]: the longer of the two pumps' ``pump_saturated``
        warnings (0 without one).
    u_peak : float
        Largest commanded |u| of the saturation warnings [V] (0 without one).
    """

    case: int
    controller: str
    anti_windup: str
    tracking_Me: float
    sync_Me: float
    ok: bool
    fatal: tuple
    saturation_s: float
    u_peak: float


@dataclass(frozen=True, eq=False)
class AntiWindupStudy:
    """Rows of :func:`antiwindup_study`, the mode, the band's half-width [V] and the
    nominal pump limit u_max [V] it is centred on."""

    rows: list
    mode: str
    width: float
    u_max: float

    def row(self, case, controller, anti_windup):
        """The row of (case, controller, anti_windup)."""
        for r in self.rows:
            if (r.case, r.controller, r.anti_windup) == (case, controller, anti_windup):
                return r
        raise KeyError((case, controller, anti_windup))


def _antiwindup_row(res, case, mode):
    sat = [w for w in res.warnings if w.kind == "pump_saturated"]
    return AntiWindupRow(case=case, controller=res.controller, anti_windup=mode,
                         tracking_Me=res.tracking.Me, sync_Me=res.sync.Me, ok=res.ok,
                         fatal=tuple(w.kind for w in res.warnings if w.fatal),
                         saturation_s=max((float(w.duration) for w in sat), default=0.0),
                         u_peak=max((abs(float(w.value)) for w in sat), default=0.0))


def antiwindup_study(all_runs, controllers=ANTIWINDUP_CONTROLLERS, mode="freeze",
                     progress=None):
    """``controllers`` with the anti-windup option beside the comparison runs without it.

    The comparison runs (the paper's law, ``anti_windup="off"``) are reused
    as the "off" rows; each controller of ``controllers`` present in a case
    of ``all_runs`` runs once more with the same plant, nominal model, gains
    (but ``anti_windup=mode``), engine and horizon.

    Parameters
    ----------
    all_runs : sequence of CaseRuns
    controllers : sequence of str
    mode : str
        A mode of :data:`erectctl.controllers.gains.ANTI_WINDUP_MODES` other than "off".
    progress : callable, optional
        Called with one line per run started.

    Returns
    -------
    AntiWindupStudy
    """
    rows = []
    width = Gains().anti_windup_width
    u_max = math.nan
    for runs in all_runs:
        u_max = runs.nominal.pump.u_max
        base = Gains() if runs.gains is None else runs.gains.rise
        gains = dataclasses.replace(base, anti_windup=mode)
        width = gains.anti_windup_width
        for name in controllers:
            if name not in runs.results:
                continue
            off = runs.results[name]
            rows.append(_antiwindup_row(off, runs.case, base.anti_windup))
            if progress is not None:
                progress(f"anti-windup study, case {runs.case}: {name}, {mode}")
            res = simulate(name, runs.case, engine=runs.engine, params=runs.params,
                           nominal=runs.nominal, gains=gains, t_final=off.t[-1])
            rows.append(_antiwindup_row(res, runs.case, mode))
    return AntiWindupStudy(rows=rows, mode=mode, width=float(width), u_max=float(u_max))
