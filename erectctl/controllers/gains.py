"""Gains of the paper's controllers and the parameter vectors the compiled laws read.

:class:`Gains` (model-based controllers) and :class:`PIDGains` (PID-CC) are
frozen, validated dataclasses; :func:`controller_vector` and
:func:`pid_vector` pack them, the RBF centres and the nominal model into the
float64 vectors of the layouts ``C_*`` and ``P_*`` below, which
:func:`erectctl.controllers.rise.rise_law`,
:func:`erectctl.controllers.flow.flow_law` and
:func:`erectctl.controllers.pid.pid_cc_law` read (numba freezes these
module-level integers as compile-time constants).

Layer: controllers.  Imports the model layer only.
"""

import math
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import ArrayLike

from .._validate import check_field
from ..errors import ParameterError
from ..model import packing as L
from ..model.parameters import Parameters
from .compensation import (COLLISION_CODES, CollisionCompensation, collision_mode,
                           derived_stage_lambda, stage_prebuild_time)
from .nn import MAX_NEURONS, N_INPUT, RBFNetwork, paper_network
from .trajectory import Trajectory

__all__ = [
    "C_K1", "C_K2", "C_K3", "C_K4", "C_KR", "C_KS", "C_BETA", "C_GAMMA", "C_EPS_SIGN",
    "C_EPS_STAGE", "C_NN_WIDTH", "C_NN_N", "C_NN_OFFSET", "C_NN_SCALE", "C_COLL_MODE",
    "C_COLL_LAMBDA", "C_COLL_TP", "C_AW_MODE", "C_AW_WIDTH", "C_NN_UNITS", "C_CENTRES",
    "C_NOMINAL", "N_CONTROLLER_PARAMS", "NN_UNITS", "P_KP", "P_KI", "P_KD", "P_KC",
    "P_NOMINAL", "N_PID_PARAMS",
    "CONTROLLER_NAMES", "Gains", "PIDGains", "ANTI_WINDUP_MODES", "controller_vector",
    "pid_vector", "check_controller", "paper_controller_vector",
]

#: Layout of the controller parameter vector of the model-based laws.
C_K1, C_K2, C_K3, C_K4, C_KR, C_KS, C_BETA, C_GAMMA = 0, 1, 2, 3, 4, 5, 6, 7
C_EPS_SIGN, C_EPS_STAGE, C_NN_WIDTH, C_NN_N = 8, 9, 10, 11
#: Network input scaling (offset, scale: N_INPUT entries each, see nn.network_input).
C_NN_OFFSET = 12
C_NN_SCALE = C_NN_OFFSET + N_INPUT
#: Collision compensation: mode (compensation.COLLISION_CODES), stage-change
#: pre-build fraction lambda [-] and pre-build time T_p [s].
C_COLL_MODE = C_NN_SCALE + N_INPUT
C_COLL_LAMBDA = C_COLL_MODE + 1
C_COLL_TP = C_COLL_MODE + 2
#: Anti-windup of the integral actions (ours): mode (index in ANTI_WINDUP_MODES)
#: and the half-width of its band around the pump limit [V].
C_AW_MODE = C_COLL_MODE + 3
C_AW_WIDTH = C_COLL_MODE + 4
#: Units of the network output (index in NN_UNITS): 0 = normalised (multiplied
#: by Jbar0), 1 = SI (a thrust [N], the literal Eq. 36).
C_NN_UNITS = C_COLL_MODE + 5
C_CENTRES = C_COLL_MODE + 6
C_NOMINAL = C_CENTRES + MAX_NEURONS * N_INPUT
N_CONTROLLER_PARAMS = C_NOMINAL + L.N_PARAMS

#: Layout of the PID-CC parameter vector (followed by the nominal geometry).
P_KP, P_KI, P_KD, P_KC = 0, 1, 2, 3
P_NOMINAL = 4
N_PID_PARAMS = P_NOMINAL + L.N_PARAMS


# ---------------------------------------------------------------------------
# Gains: typed, documented, validated, and packed into the vectors above.
# ---------------------------------------------------------------------------

CONTROLLER_NAMES = ("RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC")

#: Anti-windup modes of the RISE family (ours, not the paper's): "off" (the
#: paper's law) and "freeze" (conditional integration,
#: :func:`erectctl.controllers.rise.anti_windup_factor`); packed as the index.
ANTI_WINDUP_MODES = ("off", "freeze")

#: Readings of the units of the network output W_hat^T h (packed as the index):
#: "normalised" (our reading of the paper, the default): [rad/s^2], multiplied by
#: Jbar0 into the thrust like the robust and RISE terms, an equivalent integral
#: gain Gamma sum h_j^2 of about 4800 1/s^2 with the paper's Gamma = 1000;
#: "si": the literal Eq. 36, F_t = -F_d - W_hat^T h with the output a thrust
#: [N], the same Gamma then an equivalent integral gain Gamma sum h_j^2 / Jbar0
#: of about 0.05 1/s^2 (docs/model.md Section 9).
NN_UNITS = ("normalised", "si")


def _gain(default, unit, doc, lo=0.0, lo_open=False):
    return field(default=default, metadata=dict(unit=unit, doc=doc, lo=lo, hi=math.inf,
                                                lo_open=lo_open, hi_open=True))


def _validate(obj, group):
    for f in fields(obj):
        if "unit" in f.metadata and not (f.metadata.get("optional")
                                         and getattr(obj, f.name) is None):
            object.__setattr__(obj, f.name, check_field(f"{group}.{f.name}",
                                                        getattr(obj, f.name), f.metadata))


@dataclass(frozen=True)
class Gains:
    """Gains of the model-based controllers (paper Section 4), in the
    normalisation of the module docstring.

    The defaults are the paper's (k1 = k2 = 10, k3 = k4 = 30, k_r = 20,
    beta = 5, Gamma = 1000 I) plus k_s, which the paper leaves unspecified.

    ``collision`` selects the collision compensation
    (:class:`~erectctl.controllers.compensation.CollisionCompensation`, or its
    string: "off", "paper", "events", "full"; default "paper", our reading of
    the paper's F_0N term, so that the comparison tables are the paper's
    controllers); ``stage_lambda`` is the fraction of the stage stop's
    reaction pre-built before the stage change (modes "events" and "full"),
    None meaning derived (:func:`~erectctl.controllers.compensation.derived_stage_lambda`:
    equal thrust errors before and after the switch), and
    ``stage_prebuild_time`` its time T_p, 0 meaning derived from the pump
    capacity (:func:`~erectctl.controllers.compensation.stage_prebuild_time`)
    when the controller vector is built with the trajectory.  The comparison
    report measures the modes and sweeps lambda (a sensitivity, not a tuning).

    ``anti_windup`` (ours, not the paper's, whose law has none; default
    "off", the paper's law): "freeze" stops the RISE integral and the network
    weights from integrating in the direction that winds them up while the
    larger pump command is beyond the nominal limit u_max, smoothly over the
    band u_max +- ``anti_windup_width`` [V]
    (:func:`~erectctl.controllers.rise.anti_windup_factor`; docs/model.md
    Section 9, "Anti-windup").

    ``nn_units`` is the reading of the units of the network output (the
    paper gives none, :data:`NN_UNITS`): "normalised" (default, our reading:
    the output is an acceleration [rad/s^2] that enters the thrust multiplied
    by Jbar0, like the robust and RISE terms) or "si" (the literal Eq. 36:
    the output is a thrust [N]); with the same Gamma the second has an
    equivalent integral gain Jbar0 (about 1e5 kg m) times smaller.  The
    comparison report's assumptions section runs both.
    """

    k1: float = _gain(10.0, "1/s", "position error gain of Eq. 22", lo_open=True)
    k2: float = _gain(10.0, "1/s", "velocity error gain of Eq. 22", lo_open=True)
    k3: float = _gain(30.0, "1/s", "thrust error gain of cylinder 1 (Eq. 46)", lo_open=True)
    k4: float = _gain(30.0, "1/s", "thrust error gain of cylinder 2 (Eq. 47)", lo_open=True)
    k_r: float = _gain(20.0, "1/s", "robust feedback gain of Eq. 36")
    k_s: float = _gain(5.0, "1/s", "positive constant k_s of Eq. 36", lo_open=True)
    beta: float = _gain(5.0, "rad/s^3", "RISE sign gain of Eq. 36")
    gamma: float = _gain(1000.0, "-", "adaptation rate Gamma = gamma I of Eq. 33")
    eps_sign: float = _gain(1e-4, "rad/s", "width of the smoothed sign(z2)", lo_open=True)
    eps_stage: float = _gain(1e-3, "m", "width of the smoothed stage switch of Eq. 13",
                             lo_open=True)
    nn_width: float = _gain(10.0, "-", "Gaussian width b_j of Eq. 30", lo_open=True)
    collision: CollisionCompensation = field(
        default=CollisionCompensation.PAPER,
        metadata=dict(doc="collision compensation (CollisionCompensation)",
                      choices=tuple(m.value for m in CollisionCompensation)))
    stage_lambda: float | None = field(default=None, metadata=dict(
        unit="-", doc="fraction of the stage stop's reaction pre-built before the stage "
        "change (collision 'events', 'full'); None = derived, A2Z / (A1Z + A2Z) of the "
        "nominal areas", lo=0.0, hi=math.inf, lo_open=False, hi_open=True, optional=True))
    stage_prebuild_time: float = _gain(0.0, "s", "pre-build time T_p of the stage-change "
                                       "compensation; 0 = derived (stage_prebuild_time)")
    anti_windup: str = field(default="off", metadata=dict(
        doc="anti-windup of the RISE integral and the network weights (ours, not the "
        "paper's): off = the paper's law, freeze = conditional integration beyond u_max",
        choices=ANTI_WINDUP_MODES))
    anti_windup_width: float = _gain(0.1, "V", "half-width of the anti-windup band around "
                                     "the nominal pump limit u_max", lo_open=True)
    nn_units: str = field(default="normalised", metadata=dict(
        doc="units of the network output W_hat^T h: normalised = [rad/s^2] multiplied by "
        "Jbar0 (our reading of the paper), si = a thrust [N] (the literal Eq. 36)",
        choices=NN_UNITS))

    def __post_init__(self):
        _validate(self, "gains")
        object.__setattr__(self, "collision", collision_mode(self.collision))
        for name, choices in (("anti_windup", ANTI_WINDUP_MODES), ("nn_units", NN_UNITS)):
            value = getattr(self, name)
            if not isinstance(value, str) or value not in choices:
                raise ParameterError(f"gains.{name} = {value!r} is not one of "
                                     f"{', '.join(repr(m) for m in choices)}")


@dataclass(frozen=True)
class PIDGains:
    """Gains of PID-CC (paper Section 4): k_P, k_I, k_D on the angle error
    [V/rad, V/(rad s), V s/rad] and the dimensionless cross-coupling k_C."""

    kP: float = _gain(40.0, "V/rad", "proportional gain")
    kI: float = _gain(80.0, "V/(rad s)", "integral gain")
    kD: float = _gain(0.0, "V s/rad", "derivative gain")
    kC: float = _gain(1.5, "-", "cross-coupling gain")

    def __post_init__(self):
        _validate(self, "pid")


def controller_vector(gains: Gains, nominal: Parameters,
                      centres: RBFNetwork | ArrayLike | None = None, *,
                      use_network: bool = True, robust: bool = True,
                      traj: Trajectory | None = None) -> np.ndarray:
    """Pack gains, network, collision compensation and the nominal model for :func:`rise_law`.

    Parameters
    ----------
    gains : Gains
    nominal : Parameters
        The controller's nominal model.
    centres : RBFNetwork or array_like (n, 4), optional
        The network (centres with their input scaling) or bare centres (the
        paper's scaling: offset 0, scale 1); default
        :func:`erectctl.controllers.nn.paper_network`.
    use_network : bool
        False gives RISE-TAS / RFC-TAS (no weights).
    robust : bool
        False zeroes k_r and beta (RFC-TAS).
    traj : Trajectory, optional
        The planned reference; with it a stage-change compensation whose
        ``stage_prebuild_time`` is 0 gets its derived T_p
        (:func:`~erectctl.controllers.compensation.stage_prebuild_time`).
        Without it T_p stays 0 and the pre-build is inactive (the vectors of
        the flow block and of the linearization at holds, where the
        reference does not move, need none); :func:`erectctl.simulate` and
        :func:`erectctl.closed_loop` always pass it.

    Raises
    ------
    ParameterError
        For centres of a wrong shape.
    """
    cp = np.zeros(N_CONTROLLER_PARAMS)
    cp[C_K1], cp[C_K2], cp[C_K3], cp[C_K4] = gains.k1, gains.k2, gains.k3, gains.k4
    cp[C_KR] = gains.k_r if robust else 0.0
    cp[C_KS] = gains.k_s
    cp[C_BETA] = gains.beta if robust else 0.0
    cp[C_GAMMA], cp[C_EPS_SIGN], cp[C_EPS_STAGE] = gains.gamma, gains.eps_sign, gains.eps_stage
    cp[C_NN_WIDTH] = gains.nn_width
    cp[C_NN_OFFSET:C_NN_OFFSET + N_INPUT] = 0.0
    cp[C_NN_SCALE:C_NN_SCALE + N_INPUT] = 1.0
    mode = COLLISION_CODES[gains.collision]
    cp[C_COLL_MODE] = mode
    lam = (derived_stage_lambda(nominal) if gains.stage_lambda is None
           else gains.stage_lambda)
    cp[C_COLL_LAMBDA] = lam
    cp[C_COLL_TP] = gains.stage_prebuild_time
    cp[C_AW_MODE] = ANTI_WINDUP_MODES.index(gains.anti_windup)
    cp[C_AW_WIDTH] = gains.anti_windup_width
    cp[C_NN_UNITS] = NN_UNITS.index(gains.nn_units)
    if (gains.collision in (CollisionCompensation.EVENTS, CollisionCompensation.FULL)
            and gains.stage_prebuild_time == 0.0 and traj is not None):
        cp[C_COLL_TP] = stage_prebuild_time(traj, nominal, lam)
    if use_network:
        if centres is None:
            net = paper_network()
        elif isinstance(centres, RBFNetwork):
            net = centres
        else:
            c = np.asarray(centres, dtype=float)
            if c.ndim != 2 or c.shape[1] != N_INPUT or not 1 <= c.shape[0] <= MAX_NEURONS:
                raise ParameterError(f"centres must have shape (n, {N_INPUT}) with 1 <= n <= "
                                     f"{MAX_NEURONS}, got {c.shape}")
            net = RBFNetwork(centres=c, offset=np.zeros(N_INPUT), scale=np.ones(N_INPUT))
        cp[C_NN_N] = net.n
        cp[C_NN_OFFSET:C_NN_OFFSET + N_INPUT] = net.offset
        cp[C_NN_SCALE:C_NN_SCALE + N_INPUT] = net.scale
        cp[C_CENTRES:C_CENTRES + net.centres.size] = net.centres.ravel()
    cp[C_NOMINAL:] = nominal.packed()
    return cp


def pid_vector(gains: PIDGains, nominal: Parameters) -> np.ndarray:
    """Pack PID-CC gains and the nominal geometry for :func:`pid_cc_law`."""
    cp = np.zeros(N_PID_PARAMS)
    cp[P_KP], cp[P_KI], cp[P_KD], cp[P_KC] = gains.kP, gains.kI, gains.kD, gains.kC
    cp[P_NOMINAL:] = nominal.packed()
    return cp



def check_controller(kind: object) -> None:
    """Refuse a controller name that is not one of :data:`CONTROLLER_NAMES`.

    Raises
    ------
    ParameterError
        Naming the value and the allowed names.
    """
    if not isinstance(kind, str) or kind not in CONTROLLER_NAMES:
        raise ParameterError(f"unknown controller {kind!r}; choose one of "
                             f"{', '.join(CONTROLLER_NAMES)}")


def paper_controller_vector(kind: str, gains: Gains | None, nominal: Parameters, *,
                            centres: RBFNetwork | ArrayLike | None = None,
                            traj: Trajectory | None = None) -> np.ndarray:
    """The parameter vector of the paper's model-based controller ``kind``.

    RISE-NN-TAS uses the network, RFC-TAS drops the robust terms
    (k_r = beta = 0); ``gains`` defaults to :class:`Gains`; ``traj`` as in
    :func:`controller_vector`.
    """
    gains = Gains() if gains is None else gains
    return controller_vector(gains, nominal, centres=centres,
                             use_network=kind == "RISE-NN-TAS", robust=kind != "RFC-TAS",
                             traj=traj)
