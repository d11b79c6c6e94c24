"""How a linear model treats the model's non-smooth terms (Coulomb frictions, sign term).

The plant and the model-based laws contain terms that are non-smooth in
their exact form and smoothed in the model: the load's Coulomb friction
A_f S(theta_dot / eps_f), each seal's F_c S(x_p_dot / eps_v) (with the
same shapes in the controllers' nominal model) and the RISE sign term
beta S(z2 / eps_sign), S = :func:`erectctl.model.smoothing.smooth_sign`.
A linear model holds them at the slope they have at its operating point;
:class:`NonSmooth` names which operating point that is:

``"at_rest"``
    At the hold, every velocity and z2 zero: each smoothed term at its
    steepest, the seal friction a viscous damper F_c / eps_v, the load
    friction A_f / eps_f, the sign term the gain beta / eps_sign.  Valid for
    motions well inside the smoothing widths (a creeping load).
``"in_motion"``
    Passing the hold's angle along the case-1 reference, at the speed the
    reference has there (theta_dot_ref, rod speeds tau theta_dot_ref): the
    frictions are constant in sign, so their slope is that of the smoothed
    shape at the operating speed, S'(v_ref / eps) / eps, about 0 for
    v_ref >> eps.  The sign term's argument z2 is the tracking error, zero
    on the reference, so its slope stays beta S'(0) / eps_sign.
``"excluded"``
    The Coulomb frictions and the sign term removed (slopes 0): the smooth
    part of the loop, to which the describing functions
    (:mod:`erectctl.analysis.describing`) add the relays.

Every slope is computed from the smoothing helper itself (central
differences of :func:`~erectctl.model.smoothing.smooth_sign`), never written
again.  It enters the linear model as a factor on the term's amplitude,
k = S'(v_op / eps) / S'(0): the Jacobian of (k F_c) S(v / eps) at v = 0 is
k F_c S'(0) / eps = F_c S'(v_op / eps) / eps, the slope at the operating
speed, while the state (where every velocity is set to 0, so no amplitude
acts) keeps its balance.

The valves (charge checks, shuttle, reliefs, anti-cavitation checks, the
charge relief) are driven by pressures, not velocities, and each treatment
takes their slopes at its operating point's pressures.  At rest and
excluded these are the hold's (the reliefs closed, slope ~0; the rod sides
at the charge pressure, where the charge check and shuttle conduct, the
charge relief passing the charge pump's flow).  In motion they are those of
the steady passage at the reference's speed
(:func:`erectctl.analysis.operating.motion_point`): the pumps then move the
displaced flows, and the charge circuit must replace (A_Z - A_F) x_p_dot.
With the limited supply at the paper's speeds that exceeds the charge pump
(81 L/min against about 170 L/min per cylinder at 30 deg): the charge relief
shuts, the charge pressure falls to about 0.17 MPa and the rod sides to
about 0.09 MPa, fed from tank through the anti-cavitation checks, whose
slope (G_makeup = 2e-7 m^3/(s Pa), 20 times the charge check's) then ties
the low line.  The in-motion linear model takes the state of the passage
with its velocities set to 0 (stage positions, pressures, charge
pressures), its pump commands, and the Coulomb slopes of the factors
(:attr:`NonSmooth.charge` says where the charge circuit is).  The ideal
Eq. 15 valve (``fluid.circuit = "ideal"``) switches with the rod velocity;
its in-motion treatment is not modelled (ParameterError).

Layer: analysis.  Imports the model and controllers layers.
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from ..controllers.gains import Gains
from ..controllers.protocol import Controller
from ..model.parameters import Parameters
from ..controllers.trajectory import TrajectorySpec, build_trajectory
from ..errors import ParameterError
from ..model.kinematics import lever_arm
from ..model.smoothing import smooth_sign

__all__ = ["TREATMENTS", "DEFAULT_TREATMENT", "NonSmooth", "check_treatment",
           "nonsmooth_treatment", "smoothed_slope", "reference_speed", "REFERENCE_CASE"]

#: The treatments of the non-smooth terms, in the order of the tables.
TREATMENTS = ("in_motion", "at_rest", "excluded")
#: Default of :func:`erectctl.analysis.margins`, ``margins_table`` and ``bode_data``.
DEFAULT_TREATMENT = "in_motion"
#: Erection case whose reference gives the in-motion operating speed.
REFERENCE_CASE = 1
#: Central-difference step of :func:`smoothed_slope`, as a fraction of the width [-].
_SLOPE_STEP = 1e-4


def check_treatment(treatment):
    """``treatment`` if it is one of :data:`TREATMENTS` (ParameterError otherwise)."""
    if not isinstance(treatment, str) or treatment not in TREATMENTS:
        raise ParameterError(f"treatment = {treatment!r} is not one of {', '.join(TREATMENTS)} "
                             f"(how the linear model treats the Coulomb and sign terms)")
    return treatment


def smoothed_slope(v, width):
    """Slope of the smoothed sign S(v / width) at ``v``, from the helper itself [1/unit of v].

    Central differences of :func:`erectctl.model.smoothing.smooth_sign` with a
    step of 1e-4 width; 1 / width at v = 0, rounding to 0 for |v| >> width.
    """
    h = _SLOPE_STEP * width
    return (smooth_sign(v + h, width) - smooth_sign(v - h, width)) / (2.0 * h)


def reference_speed(theta0, params=None):
    """(t, theta_dot) where the case-1 reference passes ``theta0`` [s], [rad/s].

    The reference is planned for ``params``' load (the controller's nominal
    model, as in :func:`erectctl.simulate`); it rises monotonically from
    rest to pi/2, so the passage is unique.
    """
    from scipy.optimize import brentq

    traj = build_trajectory(TrajectorySpec.for_case(REFERENCE_CASE, params))
    t_end = traj.duration
    if not float(traj(0.0)[0]) < theta0 < float(traj(t_end)[0]):
        raise ParameterError(f"theta0 = {theta0!r} rad is not passed by the case-"
                             f"{REFERENCE_CASE} reference")
    t = brentq(lambda s: float(traj(s)[0]) - theta0, 0.0, t_end, xtol=1e-12)
    return float(t), float(traj(t)[1])


@dataclass(frozen=True)
class NonSmooth:
    """The treatment of the non-smooth terms in one linear model.

    Attributes
    ----------
    treatment : str
        One of :data:`TREATMENTS`.
    theta_dot : float
        Operating erection rate [rad/s] (0 at rest and excluded).
    rod_speed : float
        Operating rod speed tau theta_dot of both cylinders [m/s].
    t_pass : float
        Time at which the case-1 reference passes the angle [s] (NaN unless in motion).
    load_factor, seal_factor, sign_factor : float
        Factor on A_f (plant and nominal model), on F_c1 and F_c2 (plant and
        nominal model) and on beta: the slope at the operating point over the
        slope at rest [-] (1 at rest, 0 excluded).
    charge : dict
        In motion, the charge circuits at the steady passage
        (:func:`erectctl.analysis.operating.motion_point`), the larger value
        of the two cylinders: ``pump`` (the charge pump's flow), ``lines``
        (what the lines take from the charge circuit), ``relief`` (the
        charge relief's flow to tank), ``tank`` (what the anti-cavitation
        checks take from the tank) [m^3/s], ``rod_pressure`` (the lower rod
        side) and ``charge_pressure`` (the lower charge circuit) [Pa];
        empty at rest and excluded (the hold's: relief passing the pump's
        flow, rod sides at P_charge).  ``pump`` is 0 with the unlimited
        supply (charge.supply = "unlimited"), which has no pump.
    """

    treatment: str
    theta_dot: float
    rod_speed: float
    t_pass: float
    load_factor: float
    seal_factor: float
    sign_factor: float
    charge: Mapping[str, float] = field(default_factory=dict)

    @property
    def charge_saturated(self) -> bool:
        """True in motion when the charge relief passes under 1 % of the charge pump's flow:
        the lines take the whole charge flow and the tank makes up the rest."""
        c = self.charge
        return bool(c) and c["pump"] > 0.0 and c["relief"] < 0.01 * c["pump"]

    def _charge_text(self):
        c = self.charge
        if not c:
            return ""
        lpm = 6e4
        state = (f"rod sides {1e-6 * c['rod_pressure']:.3g} MPa, charge circuits "
                 f"{1e-6 * c['charge_pressure']:.3g} MPa")
        if c["pump"] == 0.0:
            return (f"; unlimited charge supply: the lines take {lpm * c['lines']:.3g} L/min "
                    f"from it, {state}")
        if self.charge_saturated:
            return (f"; charge supply saturated: the lines take all {lpm * c['pump']:.3g} L/min "
                    f"of the charge pump and {lpm * c['tank']:.3g} L/min from tank, {state}")
        return (f"; charge relief passing {lpm * c['relief']:.3g} of the charge pump's "
                f"{lpm * c['pump']:.3g} L/min, {state}")

    @property
    def label(self) -> str:
        """One line naming the model, for tables and system names."""
        if self.treatment == "at_rest":
            return "at rest (smoothed Coulomb and sign slopes at zero velocity)"
        if self.treatment == "excluded":
            return "excluded (Coulomb frictions and sign term removed)"
        return (f"in motion (case-1 reference at {self.theta_dot:.4g} rad/s, rods "
                f"{1e3 * self.rod_speed:.4g} mm/s: Coulomb slopes x{self.seal_factor:.3g} "
                f"seal, x{self.load_factor:.3g} load, sign term x{self.sign_factor:.3g}"
                f"{self._charge_text()})")

    def as_dict(self) -> dict[str, object]:
        """JSON-safe fields and the label."""
        return {"treatment": self.treatment, "label": self.label,
                "theta_dot": self.theta_dot, "rod_speed": self.rod_speed,
                "t_pass": None if math.isnan(self.t_pass) else self.t_pass,
                "load_factor": self.load_factor, "seal_factor": self.seal_factor,
                "sign_factor": self.sign_factor, "charge": dict(self.charge),
                "charge_saturated": self.charge_saturated}

    def scaled_parameters(self, params: Parameters) -> Parameters:
        """``params`` with the Coulomb amplitudes times their factors (itself at rest)."""
        if self.treatment == "at_rest":
            return params
        cyl = params.cylinder
        return params.replace(load={"A_f": params.load.A_f * self.load_factor},
                              cylinder={"Fc1": cyl.Fc1 * self.seal_factor,
                                        "Fc2": cyl.Fc2 * self.seal_factor})

    def scaled_gains(self, controller: str | Controller, gains: object) -> object:
        """The gains of a paper RISE law with beta times the sign factor (itself otherwise).

        A :class:`~erectctl.controllers.protocol.Controller` object or PID
        gains are returned unchanged: their terms are their own.
        """
        if self.sign_factor == 1.0 or not isinstance(controller, str):
            return gains
        if gains is None:
            if controller == "PID-CC":
                return None
            gains = Gains()
        if not isinstance(gains, Gains):
            return gains
        return replace(gains, beta=gains.beta * self.sign_factor)


def nonsmooth_treatment(treatment, theta0, params, *, nominal, gains=None):
    """The :class:`NonSmooth` of ``treatment`` at the angle ``theta0`` [rad].

    ``params`` is the plant (its widths eps_f, eps_v), ``nominal`` the
    controller's model (its load plans the reference), ``gains`` the
    controller's (eps_sign; default :class:`Gains`).
    """
    treatment = check_treatment(treatment)
    if treatment == "at_rest":
        return NonSmooth("at_rest", 0.0, 0.0, math.nan, 1.0, 1.0, 1.0)
    if treatment == "excluded":
        return NonSmooth("excluded", 0.0, 0.0, math.nan, 0.0, 0.0, 0.0)
    if params.fluid.circuit != "charged":
        raise ParameterError(
            f"treatment = 'in_motion' with fluid.circuit = {params.fluid.circuit!r}: the "
            f"ideal Eq. 15 valve switches with the rod velocity, and its in-motion slope is "
            f"not modelled; use the charged circuit or treatment = 'at_rest'")
    t_pass, theta_dot = reference_speed(theta0, nominal)
    tau = float(lever_arm(theta0, params.mechanism.geometry)[0])
    rod = tau * theta_dot
    eps_f, eps_v = params.load.eps_f, params.cylinder.eps_v
    eps_sign = (gains if isinstance(gains, Gains) else Gains()).eps_sign
    # z2, the sign term's argument, is zero on the reference
    z2 = 0.0
    return NonSmooth(
        "in_motion", theta_dot, rod, t_pass,
        load_factor=smoothed_slope(theta_dot, eps_f) / smoothed_slope(0.0, eps_f),
        seal_factor=smoothed_slope(rod, eps_v) / smoothed_slope(0.0, eps_v),
        sign_factor=smoothed_slope(z2, eps_sign) / smoothed_slope(0.0, eps_sign))
