"""Frequency-domain margins of the loops at holds.

:func:`margins` (loop-at-a-time, common/differential mode, disk margins),
:func:`margins_table` over erection angles, the frequency responses of
:func:`bode_data` (drawn by :func:`bode_by_angle`), and the poles, zeros and
margins at a hold of ``erectctl linearize`` (:func:`hold_summary`).

The steps the discrete-time and describing-function analyses share are
public here: the common/differential coordinates (:data:`MODE_T`), closing
channels (:func:`close_channels`), merging the controller's integrators
(:func:`effective_integrators`), the scaled realisation, the SISO loops of
:data:`LOOPS` and their margins (:func:`siso_margins`,
:func:`mimo_disk_margin`, :func:`margin_row`).

Layer: analysis.  Imports the model layer, the linear models and
:mod:`erectctl.figures` (for :func:`bode_by_angle`).
"""

import math
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize

from .._lazy import control
from ..controllers.gainfile import GainSet
from ..controllers.gains import Gains, PIDGains
from ..controllers.protocol import Controller
from ..errors import ParameterError
from ..figures import bode_figure
from ..model.dynamics import OUTPUT_NAMES
from ..model.parameters import Parameters
from .linear import linear_model
from .nonsmooth import DEFAULT_TREATMENT, check_treatment
from .operating import DEFAULT_ANGLES_DEG

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = ["margins", "margins_table", "bode_data", "BodeData", "bode_by_angle", "LOOPS",
           "DEFAULT_OMEGA", "MODE_T", "MODE_TINV", "close_channels", "effective_integrators",
           "scaled_realisation", "siso_loops", "siso_margins", "mimo_disk_margin",
           "margin_row", "controller_name", "transmission_zeros", "hold_summary",
           "MIMO_COORDINATES"]

#: Default frequency grid of the margins [rad/s]: 1e-4 .. 1e5 rad/s, 901 points.
DEFAULT_OMEGA = np.logspace(-4.0, 5.0, 901)

#: The loops of :func:`margins`: name -> (coordinates, channel broken).
LOOPS = {
    "u1": ("cylinder", 0),
    "u2": ("cylinder", 1),
    "common": ("mode", 0),
    "differential": ("mode", 1),
}
#: u = T v with v = (u_c, u_d): u1 = u_c + u_d, u2 = u_c - u_d (common and
#: differential mode); :data:`MODE_TINV` is its inverse.
MODE_T = np.array([[1.0, 1.0], [1.0, -1.0]])
MODE_TINV = 0.5 * MODE_T


def close_channels(G, closed):
    """Close the channels ``closed`` of the square system G with u_c = y_c (positive).

    Parameters
    ----------
    G : tuple of ndarray
        (A, B, C, D) of a system with as many inputs as outputs.
    closed : sequence of int
        The channels closed (input i fed by output i).

    Returns
    -------
    tuple of ndarray
        (A, B, C, D) from the remaining inputs to the remaining outputs.
    """
    A, B, C, D = G
    m = B.shape[1]
    c = np.asarray(closed, dtype=int)
    o = np.array([i for i in range(m) if i not in set(c.tolist())], dtype=int)
    M = np.linalg.inv(np.eye(c.size) - D[np.ix_(c, c)])
    Bc, Cc = B[:, c], C[c, :]
    A2 = A + Bc @ M @ Cc
    B2 = B[:, o] + Bc @ M @ D[np.ix_(c, o)]
    C2 = C[o, :] + D[np.ix_(o, c)] @ M @ Cc
    D2 = D[np.ix_(o, o)] + D[np.ix_(o, c)] @ M @ D[np.ix_(c, o)]
    return A2, B2, C2, D2


def effective_integrators(lin):
    """Matrices of the linear model ``lin`` with the controller's integrators merged into one.

    At a held reference the RISE integral I and the network weights W_hat
    act on the loop only through I + h^T W_hat (h is constant), so their
    columns in [A; C] are multiples of one vector: in an orthonormal basis
    whose first vector is c = (1, h) / |(1, h)| the other n coordinates have
    zero columns -- they are driven by z2 but seen by nothing (unobservable
    integrators: the split between I and the network is not determined at a
    hold).  They are dropped, which leaves every transfer function unchanged;
    the kept coordinate is named ``I_eff``.  Without a network, or if the
    columns are not of rank one, the matrices are returned unchanged.

    ``lin`` has A, B, C, D, x_scale and states (the linear models of
    :mod:`erectctl.analysis.linear`).  Returns (A, B, C, D, x_scale, state names).
    """
    names = list(lin.states)
    block = [i for i, s in enumerate(names) if s == "rise_integral" or re.fullmatch(r"W\d+", s)]
    A, B, C, D, xs = lin.A, lin.B, lin.C, lin.D, lin.x_scale
    if len(block) < 2:
        return A, B, C, D, xs, names
    cols = np.vstack([A[:, block], C[:, block]])
    _u, sv, vt = np.linalg.svd(cols)
    if not sv[1] <= 1e-6 * sv[0]:
        return A, B, C, D, xs, names
    n = A.shape[0]
    T = np.eye(n)
    T[np.ix_(block, block)] = vt.T
    A2, B2, C2 = T.T @ A @ T, T.T @ B, C @ T
    keep = [i for i in range(n) if i not in block[1:]]
    names = [names[i] for i in keep]
    names[block[0]] = "I_eff"
    xs = xs[keep].copy()
    return A2[np.ix_(keep, keep)], B2[keep, :], C2[:, keep], D, xs, names


def scaled_realisation(G, x_scale):
    """The realisation G = (A, B, C, D) in states divided by their typical magnitude.

    The transfer function is the same; ``x_scale`` holds the typical
    magnitude of each state (SI units).  Returns (A, B, C, D).
    """
    A, B, C, D = G
    xs = x_scale
    return (A * xs[None, :] / xs[:, None], B / xs[:, None], C * xs[None, :], D)


def _disk(alpha):
    """Gain interval [-] and phase margin [deg] of a symmetric (skew 0) disk margin alpha.

    The disk D(alpha) = {(1 + a d) / (1 - a d), |d| <= 1}, a = alpha / 2,
    meets the real axis at gmin = (1 - a)/(1 + a) and gmax = (1 + a)/(1 - a)
    and covers phases up to 2 atan(a).  For alpha >= 2 the disk is a half
    plane: every gain reduction (gmin = 0) and increase, and 90 deg.
    """
    if not alpha > 0.0:
        return (1.0, 1.0), 0.0
    a = 0.5 * alpha
    if a >= 1.0:
        return (0.0, math.inf), 90.0
    return ((1.0 - a) / (1.0 + a), (1.0 + a) / (1.0 - a)), math.degrees(2.0 * math.atan(a))


def _response(A, B, C, D, omega, dt=0.0):
    """Frequency response C (s - A)^-1 B + D, shape (n_out, n_in, n_omega).

    s = jw (``dt`` = 0), or z = exp(jw dt) for a discrete system of sample
    time ``dt`` [s].
    """
    n = A.shape[0]
    s = np.exp(1j * omega * dt) if dt else 1j * omega
    M = s[:, None, None] * np.eye(n)[None, :, :] - A[None, :, :]
    X = np.linalg.solve(M, np.broadcast_to(B, (omega.size,) + B.shape))
    H = np.einsum("ij,wjk->wik", C, X) + D[None, :, :]
    return np.moveaxis(H, 0, -1)


def _grid(omega, *pole_sets):
    """``omega`` refined around every lightly damped pole, so no resonance is missed."""
    extra = []
    lo, hi = omega[0], omega[-1]
    for poles in pole_sets:
        for p in poles:
            w = abs(p)
            if not lo < w < hi or p.imag <= 0.0:
                continue
            zeta = min(max(-p.real / w, 1e-4), 0.5)
            extra.append(w * (1.0 + zeta * np.linspace(-6.0, 6.0, 61)))
    grid = np.concatenate([omega] + extra)
    return np.unique(grid[(grid >= lo) & (grid <= hi)])


def _s_poles(poles, dt):
    """Poles as rates [1/s]: the poles themselves, or log(z) / dt of discrete ones.

    A discrete pole at z = 0 (a pure delay) maps to -inf.
    """
    if not dt:
        return poles
    z = np.asarray(poles, dtype=complex)
    out = np.full(z.shape, -np.inf + 0j)
    nz = z != 0
    out[nz] = np.log(z[nz]) / dt
    return out


def _bracket(w, f, w0):
    """The grid interval [w_k, w_k+1] nearest ``w0`` where ``f`` changes sign, or None."""
    k = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) <= 0.0)
    if k.size == 0:
        return None
    j = k[np.argmin(np.abs(0.5 * (w[k] + w[k + 1]) - w0))]
    return float(w[j]), float(w[j + 1])


def _exact_crossings(L, w, H, gm, pm, w180, wc, dt):
    """The margins at the crossover frequencies refined on the exact response.

    :func:`control.stability_margins` finds the crossings of a frequency
    response by interpolating a smoothing spline through the grid, whose
    error (about 0.4 % on a 100-per-decade grid, and changing with scipy's
    spline code) shows in the margins.  Each crossing it reports is
    bracketed by the two grid points around it where the exact response
    changes sign (Im H for the phase crossover, where Re H < 0; |H| - 1 for
    the gain crossover) and solved there by :func:`scipy.optimize.brentq`
    (xtol 1e-12 relative) on H = C (s - A)^-1 B + D itself; the margins are
    then read from H at those frequencies.  A crossing at the Nyquist
    frequency of a discrete loop, where H is real, is exact already.
    """
    A, B, C, D = L

    def h(x):
        return complex(_response(A, B, C, D, np.array([x]), dt)[0, 0, 0])

    nyq = math.pi / dt if dt else math.inf
    if np.isfinite(w180) and w180 < nyq * (1.0 - 1e-12):
        f = np.where(H.real < 0.0, H.imag, np.nan)
        ok = np.isfinite(f)
        br = _bracket(w[ok], f[ok], w180) if ok.sum() > 1 else None
        if br is not None and br[0] < br[1] and np.sign(h(br[0]).imag) != np.sign(h(br[1]).imag):
            w180 = optimize.brentq(lambda x: h(x).imag, *br, xtol=1e-12 * br[1])
            gm = 1.0 / abs(h(w180))
    elif np.isfinite(w180):
        gm = 1.0 / abs(h(w180))
    if np.isfinite(wc) and wc < nyq * (1.0 - 1e-12):
        br = _bracket(w, np.abs(H) - 1.0, wc)
        if br is not None and br[0] < br[1]:
            g0, g1 = abs(h(br[0])) - 1.0, abs(h(br[1])) - 1.0
            if g0 == 0.0 or g1 == 0.0 or np.sign(g0) != np.sign(g1):
                wc = optimize.brentq(lambda x: abs(h(x)) - 1.0, *br, xtol=1e-12 * br[1])
                pm = (math.degrees(np.angle(h(wc))) + 360.0) % 360.0 - 180.0
    return gm, pm, w180, wc


def siso_margins(L, omega, *, closed_stable, dt=0.0):
    """Classical and disk margins of the SISO negative-feedback loop L = (A, B, C, D).

    ``omega`` is the frequency grid [rad/s] (refined here around lightly
    damped poles); ``closed_stable`` whether the closed loop is stable (the
    disk margin is 0 otherwise).  ``dt`` > 0: a discrete loop of sample time
    ``dt`` [s], its response on the unit circle for ``omega`` up to the
    Nyquist frequency pi / dt.  Its
    response is real at pi / dt, where the phase may cross -180 deg; the
    classical margins are read from the response mirrored a little beyond
    pi / dt (H(e^{j(2 pi/dt - w) dt}) = conj H(e^{j w dt})), so that a
    crossing there is found like any other.  Returns the dict of one loop of
    :func:`margins` (``margins(...)["loops"][loop]``).
    """
    A, B, C, D = L
    ol = np.linalg.eigvals(A)
    cl = np.linalg.eigvals(A - B @ C / (1.0 + D[0, 0]))
    ol_s = _s_poles(ol, dt)
    w = _grid(omega, ol_s, _s_poles(cl, dt))
    H = _response(A, B, C, D, w, dt)[0, 0]
    wm, Hm = w, H
    if dt:
        nyq = math.pi / dt
        below = w < nyq
        wm = np.concatenate([w, 2.0 * nyq - w[below][-8:][::-1]])
        Hm = np.concatenate([H, np.conj(H[below][-8:][::-1])])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _sm, w180, wc, _wms = control.stability_margins(control.frd(Hm, wm))
        dm, _dgm, _dpm = control.disk_margins(control.ss(A, B, C, D, dt), w, skew=0.0)
    if dt:
        w180, wc = (min(float(v), math.pi / dt) if np.isfinite(v) else v for v in (w180, wc))
    gm, pm, w180, wc = _exact_crossings(L, w, H, gm, pm, w180, wc, dt)
    alpha = float(dm) if closed_stable else 0.0
    (gmin, gmax), dpm = _disk(alpha)
    finite = ol_s[np.isfinite(ol_s)]
    scale = max(1.0, float(np.max(np.abs(finite)))) if finite.size else 1.0
    gm = float(gm)
    return {
        "gain_margin": gm,
        "gain_margin_db": 20.0 * math.log10(gm) if 0.0 < gm < math.inf else
        (math.inf if gm == math.inf else -math.inf),
        "phase_margin_deg": float(pm),
        "phase_crossover": float(w180),
        "gain_crossover": float(wc),
        "stability_margin": float(np.min(np.abs(1.0 + H))),
        "disk_margin": alpha,
        "disk_gain_margin": [gmin, gmax],
        "disk_phase_margin_deg": dpm,
        "open_loop_unstable_poles": int(np.sum(ol_s.real > 1e-9 * scale)),
    }


#: The coordinates of the multiloop disk margin: name -> (perturbed channels,
#: input map T with u = T v, output map T^-1).
MIMO_COORDINATES = {
    "cylinder": ("u1, u2", np.eye(2), np.eye(2)),
    "mode": ("u_c, u_d", MODE_T, MODE_TINV),
}


def mimo_disk_margin(L, omega, *, dt=0.0, coordinates="cylinder"):
    """Multiloop disk margin of the 2x2 negative-feedback loop L = (A, B, C, D).

    Independent disk perturbations (1 + a d_i) / (1 - a d_i), |d_i| <= 1,
    a = alpha / 2, act at the same time on both channels of ``coordinates``:
    ``"cylinder"`` on u1 and u2, ``"mode"`` on the common and the
    differential command u_c, u_d (u = T v, :data:`MODE_T`).  alpha is
    1 / mu(S - I/2), the structured singular value over diagonal complex
    perturbations (skew 0), from :func:`control.disk_margins`, which takes
    slycot's mu upper bound (AB13MD); for two complex scalars that bound is
    exact.  Since each loop-at-a-time perturbation in the same coordinates is
    one member of the set, alpha is at most the disk margin of each of the
    two loops broken alone (:func:`siso_margins`) on the same grid.

    Parameters
    ----------
    L : tuple of ndarray
        (A, B, C, D) of the loop broken at the plant input, L = -G.
    omega : ndarray
        Frequency grid [rad/s], refined here around the lightly damped open-
        and closed-loop poles, as in :func:`siso_margins`.
    dt : float
        Sample time of a discrete loop [s] (0: continuous).
    coordinates : {"cylinder", "mode"}
        Which channels are perturbed together (:data:`MIMO_COORDINATES`).

    Returns
    -------
    dict
        ``coordinates``, ``channels`` (which channels), ``disk_margin``
        alpha [-] (0 if the closed loop is unstable), ``disk_gain_margin``
        [gmin, gmax] [-] and ``disk_phase_margin_deg`` [deg]: the gain and
        phase changes that both channels tolerate at once.  The ``mimo``
        dict of :func:`margins`.

    Raises
    ------
    ParameterError
        For unknown ``coordinates``.
    ImportError
        If slycot, a dependency of erectctl, is not installed.
    """
    if coordinates not in MIMO_COORDINATES:
        raise ParameterError(f"coordinates = {coordinates!r} is not one of "
                             f"{list(MIMO_COORDINATES)}")
    try:
        import slycot  # noqa: F401
    except ImportError:
        raise ImportError("slycot is not importable: erectctl depends on it for the "
                          "multiloop disk margin (control.disk_margins needs its mu upper "
                          "bound, AB13MD); install it with 'pip install slycot'") from None
    channels, T, Tinv = MIMO_COORDINATES[coordinates]
    A, B, C, D = L
    B, C, D = B @ T, Tinv @ C, Tinv @ D @ T
    ol = np.linalg.eigvals(A)
    cl = np.linalg.eigvals(A - B @ np.linalg.solve(np.eye(D.shape[0]) + D, C))
    stable = bool(np.all(np.abs(cl) < 1.0)) if dt else bool(np.all(cl.real < 0.0))
    w = _grid(np.asarray(omega, dtype=float), _s_poles(ol, dt), _s_poles(cl, dt))
    if dt:
        w = w[w <= math.pi / dt]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dm, _dgm, _dpm = control.disk_margins(control.ss(A, B, C, D, dt), w, skew=0.0)
    alpha = float(dm) if stable else 0.0
    (gmin, gmax), dpm = _disk(alpha)
    return {"coordinates": coordinates, "channels": channels, "disk_margin": alpha,
            "disk_gain_margin": [gmin, gmax], "disk_phase_margin_deg": dpm}


def controller_name(controller):
    """The name of a controller given by name or as a Controller."""
    return getattr(controller, "name", controller)


def _loop_matrices(theta0, controller, params, gains, nominal, weights, treatment):
    lin = linear_model(theta0, controller, params, gains=gains, nominal=nominal,
                       weights=weights, treatment=treatment)
    A, B, C, D, xs, names = effective_integrators(lin)
    return lin, scaled_realisation((A, B, C, D), xs), names


def siso_loops(G):
    """The SISO negative-feedback loops of :data:`LOOPS` from the break-point system G.

    G = (A, B, C, D) is a loop broken at the plant input (closing it is
    u = G u).  Returns {loop name: (A, B, C, D) of its L}.
    """
    A, B, C, D = G
    out = {}
    for name, (coords, ch) in LOOPS.items():
        if coords == "mode":
            Bm, Cm, Dm = B @ MODE_T, MODE_TINV @ C, MODE_TINV @ D @ MODE_T
        else:
            Bm, Cm, Dm = B, C, D
        A1, B1, C1, D1 = close_channels((A, Bm, Cm, Dm), [1 - ch])
        out[name] = (A1, -B1, C1, -D1)
    return out


def margins(theta0: float, controller: str | Controller, params: Parameters | None = None, *,
            omega: ArrayLike | None = None,
            gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
            nominal: Parameters | None = None, weights: ArrayLike | None = None,
            treatment: str = DEFAULT_TREATMENT) -> dict[str, Any]:
    """Stability margins of a controller's loop at the hold of angle ``theta0``.

    The loop is broken at the plant input (see :func:`linearize`), and the
    negative-feedback loop transfer function is L = -G.  Margins of four
    single loops, each broken with the other channel closed:

    * ``u1``: broken at u1, u2 closed; ``u2``: broken at u2, u1 closed;
    * ``common``: broken at u_c = (u1 + u2)/2 with u_d closed -- the
      erection (tracking) loop;
    * ``differential``: broken at u_d = (u1 - u2)/2 with u_c closed -- the
      synchronisation loop (u1 = u_c + u_d, u2 = u_c - u_d).

    Parameters
    ----------
    theta0 : float
        Erection angle of the hold [rad].
    controller : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"} or Controller
    params : Parameters, optional
    omega : array_like, optional
        Frequency grid [rad/s] (default 1e-4 .. 1e5 rad/s, 901 points), refined
        around every lightly damped open- and closed-loop pole.
    gains, nominal, weights
        As in :func:`linearize`.
    treatment : {"in_motion", "at_rest", "excluded"}
        The linear model's treatment of the Coulomb and sign terms
        (:mod:`erectctl.analysis.nonsmooth`); default in motion, the loop
        passing ``theta0`` along the case-1 reference.

    Returns
    -------
    dict
        ``angle_deg``, ``controller``; ``treatment`` (its name) and
        ``model`` (:meth:`NonSmooth.as_dict`: label, operating speeds, slope
        factors); ``closed_loop_stable`` and
        ``closed_loop_max_real`` [1/s] (largest real part of the closed-loop
        poles); ``loops``: for each of ``u1``, ``u2``, ``common``,
        ``differential`` a dict with ``gain_margin`` [-] and
        ``gain_margin_db`` [dB] (inf when the phase never crosses -180 deg;
        below 1, i.e. negative in dB, when the crossing nearest to unit
        gain is at low frequency where |L| > 1: then it is the factor by
        which the gain may *drop*),
        ``phase_margin_deg`` [deg], ``phase_crossover`` and
        ``gain_crossover`` [rad/s] (NaN when absent), ``stability_margin``
        (least distance of L(jw) to -1), ``disk_margin`` (the symmetric disk
        margin alpha = 1 / max_w |S - T|/2, 0 if the closed loop is
        unstable), ``disk_gain_margin`` [gmin, gmax] [-],
        ``disk_phase_margin_deg`` [deg] and ``open_loop_unstable_poles``;
        ``mimo`` and ``mimo_mode``: the multiloop disk margins of
        :func:`mimo_disk_margin`, u1 and u2 perturbed together and u_c and
        u_d perturbed together; ``u_hold`` and ``u_ctrl_at_hold``: the plant's
        commands at the model's operating point (the hold; in motion the steady
        passage, :func:`~erectctl.analysis.operating.motion_point`) and the
        controller's output there [V].

    Notes
    -----
    Classical margins come from :func:`control.stability_margins` on the
    frequency response over ``omega`` (its polynomial method would go
    through a transfer function of order ~20 whose poles span six decades);
    disk margins from :func:`control.disk_margins` (skew 0; the multiloop
    ones with slycot's mu bound).  Open-loop unstable poles (with fixed commands the plant
    drifts, a real pole near +1e-3 1/s, see :func:`linearize`) make the
    classical margins need a Nyquist reading; ``closed_loop_stable`` is the
    eigenvalue test.  For RISE-NN-TAS the RISE integral and the weights act
    only through I + h^T W_hat at a held reference; the combinations nothing
    sees (unobservable integrators) are removed first.
    """
    check_treatment(treatment)
    omega = DEFAULT_OMEGA if omega is None else np.asarray(omega, dtype=float)
    if controller is None:
        raise ParameterError("margins need a controller: the plant alone has no loop")
    lin, G, _names = _loop_matrices(theta0, controller, params, gains, nominal, weights,
                                    treatment)
    A, B, C, D = G
    Acl = close_channels(G, [0, 1])[0]
    cl = np.linalg.eigvals(Acl)
    stable = bool(np.all(cl.real < 0.0))
    loops = {name: siso_margins(m, omega, closed_stable=stable)
             for name, m in siso_loops(G).items()}
    return {
        "angle_deg": math.degrees(lin.op.theta0),
        "controller": controller_name(controller),
        "treatment": lin.nonsmooth.treatment,
        "model": lin.nonsmooth.as_dict(),
        "closed_loop_stable": stable,
        "closed_loop_max_real": float(cl.real.max()),
        "loops": loops,
        "mimo": mimo_disk_margin((A, -B, C, -D), omega),
        "mimo_mode": mimo_disk_margin((A, -B, C, -D), omega, coordinates="mode"),
        "u_hold": [float(v) for v in lin.op.u],
        "u_ctrl_at_hold": [float(v) for v in lin.u_ctrl],
    }


def _pairs(values):
    """Complex numbers as sorted [re, im] pairs (stable order: real part, then imag)."""
    vals = sorted(np.asarray(values, dtype=complex).tolist(), key=lambda z: (z.real, z.imag))
    return [[float(z.real), float(z.imag)] for z in vals]



def transmission_zeros(G):
    """Finite invariant zeros of a square system G = (A, B, C, D) (Rosenbrock pencil).

    Generalised eigenvalues beyond 100 times the fastest pole are the
    numerical images of zeros at infinity (relative degree > 1, D ~ 0) and
    are dropped.  Returns a complex array [1/s].
    """
    from scipy.linalg import eigvals

    A, B, C, D = G
    n = A.shape[0]
    pencil = np.block([[A, B], [C, D]])
    E = np.zeros_like(pencil)
    E[:n, :n] = np.eye(n)
    z = eigvals(pencil, E)
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvals(A)))))
    return z[np.isfinite(z) & (np.abs(z) < 1e2 * scale)]


def hold_summary(angle_deg, controller=None, params=None, *, gains=None,
                 treatment=DEFAULT_TREATMENT):
    """Poles, zeros and margins of the linear model at a hold, as a JSON-able dict.

    Parameters
    ----------
    angle_deg : float
        Erection angle of the hold [deg].
    controller : str, optional
        None for the plant alone, else a controller name (loop opened at u).
    params : Parameters, optional
    gains : Gains or PIDGains, optional
    treatment : {"in_motion", "at_rest", "excluded"}
        As in :func:`margins` (default in motion).

    Returns
    -------
    dict
        ``angle_deg``; ``controller``; ``treatment`` and ``model`` (as in
        :func:`margins`); ``hold`` (u1, u2 [V], pressures [Pa],
        stage of the model's operating point: the hold, in motion the steady
        passage at the reference's speed); ``poles`` ([re, im] pairs [1/s], the eigenvalues of
        :func:`erectctl.analysis.linearize`'s model); ``zeros`` ([re, im]
        pairs) and ``zeros_of`` (which map: the plant's (u1, u2) -> (theta,
        sync_error), or the loop's (u1, u2) -> (u1_ctrl, u2_ctrl), with the
        controller's integrators merged as in
        :func:`erectctl.analysis.margins`); with a controller also
        ``closed_loop_poles`` and ``margins`` (:func:`erectctl.analysis.margins`),
        else ``margins`` is empty.
    """
    theta0 = math.radians(angle_deg)
    lin = linear_model(theta0, controller, params, gains=gains, treatment=treatment)
    op = lin.op
    report = {
        "angle_deg": float(angle_deg),
        "controller": controller,
        "treatment": lin.nonsmooth.treatment,
        "model": lin.nonsmooth.as_dict(),
        "hold": {"stage": op.stage, "u1": float(op.u[0]), "u2": float(op.u[1]),
                 **{k: op.outputs[k] for k in ("P_Z1", "P_F1", "P_Z2", "P_F2", "F1", "F2")}},
        "poles": _pairs(np.linalg.eigvals(lin.A)),
    }
    if controller is None:
        A, B, C, D = scaled_realisation((lin.A, lin.B, lin.C, lin.D), lin.x_scale)
        iy = [OUTPUT_NAMES.index("theta"), OUTPUT_NAMES.index("sync_error")]
        report["zeros"] = _pairs(transmission_zeros((A, B[:, :2], C[iy, :],
                                                     D[np.ix_(iy, [0, 1])])))
        report["zeros_of"] = ("transmission zeros of the plant's 2x2 map "
                              "(u1, u2) -> (theta, sync_error)")
        report["margins"] = {}
        return report
    A, B, C, D, xs, _names = effective_integrators(lin)
    A, B, C, D = scaled_realisation((A, B, C, D), xs)
    report["zeros"] = _pairs(transmission_zeros((A, B, C, D)))
    report["zeros_of"] = ("transmission zeros of the 2x2 loop broken at the plant input, "
                          "(u1, u2) -> (u1_ctrl, u2_ctrl), controller integrators merged")
    report["closed_loop_poles"] = _pairs(np.linalg.eigvals(A + B @ C))
    report["margins"] = margins(theta0, controller, params, gains=gains, treatment=treatment)
    return report


def _table_rows(angles, controller, params, gains, nominal, weights, omega, treatment):
    rows = []
    for deg in angles:
        m = margins(math.radians(float(deg)), controller, params, omega=omega, gains=gains,
                    nominal=nominal, weights=weights, treatment=treatment)
        for loop, v in m["loops"].items():
            rows.append({"angle_deg": float(deg), "controller": controller_name(controller),
                         "treatment": m["treatment"], "loop": loop, **margin_row(v),
                         "closed_loop_stable": m["closed_loop_stable"],
                         "mimo_disk_margin": m["mimo"]["disk_margin"],
                         "mimo_mode_disk_margin": m["mimo_mode"]["disk_margin"]})
    return rows


def margin_row(v):
    """The flat table columns of one loop's margins (``margins(...)["loops"][loop]``)."""
    return {
        "gain_margin_db": v["gain_margin_db"],
        "phase_margin_deg": v["phase_margin_deg"],
        "gain_crossover": v["gain_crossover"],
        "phase_crossover": v["phase_crossover"],
        "stability_margin": v["stability_margin"],
        "disk_margin": v["disk_margin"],
        "disk_gmin": v["disk_gain_margin"][0],
        "disk_gmax": v["disk_gain_margin"][1],
        "disk_phase_margin_deg": v["disk_phase_margin_deg"],
        "open_loop_unstable_poles": v["open_loop_unstable_poles"],
    }


def margins_table(angles: Sequence[float] = DEFAULT_ANGLES_DEG,
                  controller: str | Controller = "RISE-NN-TAS",
                  params: Parameters | None = None, *, as_frame: bool = True,
                  omega: ArrayLike | None = None,
                  gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                  nominal: Parameters | None = None, weights: ArrayLike | None = None,
                  treatment: str = DEFAULT_TREATMENT) -> "pd.DataFrame | list[dict[str, Any]]":
    """The :func:`margins` of one controller over a list of erection angles.

    Parameters
    ----------
    angles : sequence of float
        Erection angles [deg] (each in (0, 90); avoid the stage change near
        50.7 deg, where the hold switches stops).
    controller : str or Controller
        One of :data:`erectctl.controllers.CONTROLLER_NAMES`, or any
        :class:`~erectctl.controllers.protocol.Controller`.
    params : Parameters, optional
    as_frame : bool
        True (default) returns a :class:`pandas.DataFrame`, False a list of
        dicts.
    omega, gains, nominal, weights, treatment
        As in :func:`margins` (default in motion).

    Returns
    -------
    pandas.DataFrame or list of dict
        One row per angle and loop (``u1``, ``u2``, ``common``,
        ``differential``): ``angle_deg`` [deg], ``controller``,
        ``treatment`` (the linear model, :mod:`erectctl.analysis.nonsmooth`), ``loop``,
        ``gain_margin_db`` [dB], ``phase_margin_deg`` [deg],
        ``gain_crossover`` and ``phase_crossover`` [rad/s],
        ``stability_margin`` [-], ``disk_margin`` (alpha) [-], ``disk_gmin``,
        ``disk_gmax`` [-], ``disk_phase_margin_deg`` [deg],
        ``open_loop_unstable_poles``, ``closed_loop_stable``; beside the
        loop-at-a-time ones, the multiloop disk margins of the angle
        (:func:`mimo_disk_margin`, the same in the four rows of an angle):
        ``mimo_disk_margin`` [-] (u1 and u2 perturbed together) and
        ``mimo_mode_disk_margin`` [-] (u_c and u_d together).

    Raises
    ------
    HoldStateError
        For a :class:`~erectctl.controllers.protocol.Controller` that has no
        state at a hold (no ``hold_state`` and no state at which the held
        law gives the hold's commands and rests): one line naming the
        controller and the angle and saying how to give it one
        (``hold_state=f``, :class:`~erectctl.controllers.protocol.Controller`).
    OperatingPointError
        Where the plant has no hold at an angle.
    """
    rows = _table_rows(angles, controller, params, gains, nominal, weights, omega, treatment)
    if not as_frame:
        return rows
    import pandas as pd
    return pd.DataFrame(rows)


@dataclass(frozen=True, eq=False)
class BodeData:
    """Frequency responses by erection angle, the data of :func:`bode_by_angle`.

    Attributes
    ----------
    controller : str or None
        The controller whose loops these are, or None for the plant alone.
    treatment : str
        The linear model's treatment of the Coulomb and sign terms
        (:mod:`erectctl.analysis.nonsmooth`).
    omega : ndarray
        Frequencies [rad/s].
    angles : tuple of float
        Erection angles of the holds [deg].
    panels : tuple of str
        What each response is (e.g. ``"L at common"``, ``"u_c -> theta [rad/V]"``).
    curves : tuple of tuple of ndarray
        ``curves[i][j]``: the complex response of panel j at angle i.
    """

    controller: str | None
    treatment: str
    omega: np.ndarray
    angles: tuple
    panels: tuple
    curves: tuple


def bode_data(controller: str | Controller | None,
              angles: Sequence[float] = DEFAULT_ANGLES_DEG,
              params: Parameters | None = None, *,
              loops: Sequence[str] = ("common", "differential"),
              omega: ArrayLike | None = None,
              gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
              nominal: Parameters | None = None, weights: ArrayLike | None = None,
              treatment: str = DEFAULT_TREATMENT) -> BodeData:
    """Frequency responses of the loops of ``controller`` at several holds.

    Parameters
    ----------
    controller : str, Controller or None
        A controller: the negative-feedback loop transfer functions L
        of :func:`margins` (``loops`` picks which).  None: the plant alone,
        from the common command u_c to theta and from the differential
        command u_d to the synchronisation error.
    angles : sequence of float
        Erection angles [deg].
    params : Parameters, optional
    loops : sequence of str
        Loops of :data:`LOOPS` (controller only).
    omega : array_like, optional
        Frequencies [rad/s] (default 1e-3 .. 1e4 rad/s).
    gains, nominal, weights
        As in :func:`linearize`.
    treatment : {"in_motion", "at_rest", "excluded"}
        As in :func:`margins` (default in motion).

    Returns
    -------
    BodeData
    """
    check_treatment(treatment)
    omega = np.logspace(-3.0, 4.0, 1401) if omega is None else np.asarray(omega, float)
    if controller is None:
        panels: tuple[str, ...] = ("u_c -> theta [rad/V]", "u_d -> sync_error [m/V]")
    else:
        unknown = [lp for lp in loops if lp not in LOOPS]
        if unknown:
            raise ValueError(f"unknown loop(s) {unknown}; choose from {list(LOOPS)}")
        panels = tuple(f"L at {lp}" for lp in loops)
    curves = []
    for deg in angles:
        theta0 = math.radians(float(deg))
        if controller is None:
            lin = linear_model(theta0, None, params, nominal=nominal, treatment=treatment)
            A, B, C, D = scaled_realisation((lin.A, lin.B, lin.C, lin.D), lin.x_scale)
            iy = [OUTPUT_NAMES.index("theta"), OUTPUT_NAMES.index("sync_error")]
            Bm = B[:, :2] @ MODE_T
            H = _response(A, Bm, C[iy, :], D[np.ix_(iy, [0, 1])] @ MODE_T, omega)
            curves.append((H[0, 0], H[1, 1]))
        else:
            _lin, G, _n = _loop_matrices(theta0, controller, params, gains, nominal, weights,
                                         treatment)
            sis = siso_loops(G)
            # mypy takes the unpacked (A, B, C, D) for every parameter, omega too many
            curves.append(tuple(_response(*sis[lp], omega)[0, 0]  # type: ignore[call-arg]
                                for lp in loops))
    return BodeData(controller=None if controller is None else controller_name(controller),
                    treatment=treatment, omega=omega, angles=tuple(float(a) for a in angles),
                    panels=panels, curves=tuple(curves))


def bode_by_angle(controller: str | Controller | None,
                  angles: Sequence[float] = DEFAULT_ANGLES_DEG,
                  path: str | os.PathLike[str] | None = None, *,
                  params: Parameters | None = None,
                  loops: Sequence[str] = ("common", "differential"),
                  omega: ArrayLike | None = None,
                  gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                  nominal: Parameters | None = None, weights: ArrayLike | None = None,
                  treatment: str = DEFAULT_TREATMENT) -> "Figure":
    """Bode diagrams of the loops of ``controller`` at several holds.

    :func:`bode_data` drawn by :func:`erectctl.figures.bode_figure`; the
    arguments are those of :func:`bode_data`, and ``path`` (optional) is
    where the figure is saved.

    Returns
    -------
    matplotlib.figure.Figure
    """
    data = bode_data(controller, angles, params, loops=loops, omega=omega, gains=gains,
                     nominal=nominal, weights=weights, treatment=treatment)
    return bode_figure(data, path)
