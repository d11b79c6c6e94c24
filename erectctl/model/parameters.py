"""Physical parameters of the erection mechanism, as typed, bounded specs.

Every quantity is in SI units.  Each group is a frozen dataclass whose fields
carry their unit, meaning and allowed range in the field metadata; values are
validated on construction and bad input raises :class:`ParameterError` naming
the field, the value and the bound.  The defaults are Table 1 of Zhu et al.
(2022), as reconstructed in ``shared/notes/reading-the-paper.md``, plus the
values the paper does not give, each justified in ``docs/model.md``.

The equation functions never see these objects: :meth:`Parameters.packed`
flattens them into one float64 vector whose layout is fixed in
:mod:`erectctl.model.packing`.

Examples
--------
>>> import erectctl
>>> p = erectctl.Parameters()
>>> p.load.m
10000.0
>>> q = p.replace(load={"m": 12000.0})
>>> q.load.m
12000.0
"""

import dataclasses
import math
import os
import tomllib
from collections.abc import Mapping
from typing import Any
from dataclasses import dataclass, field, fields

import numpy as np

from .._io import atomic_write_text
from .._validate import check_field, interval_text
from ..errors import ParameterError

__all__ = [
    "Mechanism", "Load", "Cylinder", "Pump", "Fluid", "Charge", "Collision", "Twist",
    "Disturbance", "Faults", "Parameters", "describe", "read_text_file", "parse_toml",
    "MAX_TOML_BYTES", "CIRCUIT_PRESETS", "check_parameters", "resolve_parameters", "GROUPS",
]

_INF = math.inf


def _p(default, unit, doc, lo=0.0, hi=_INF, lo_open=True, hi_open=True):
    """A float field with unit, meaning and allowed range ``lo < x < hi``."""
    return field(default=default, metadata=dict(
        unit=unit, doc=doc, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open))


def _nonneg(default, unit, doc, hi=_INF):
    return _p(default, unit, doc, lo=0.0, hi=hi, lo_open=False, hi_open=hi == _INF)


def _range_text(meta):
    return interval_text(meta["lo"], meta["hi"], meta["lo_open"], meta["hi_open"])


class _Group:
    """Validation shared by every parameter group."""

    _group = ""

    def __post_init__(self):
        for f in fields(self):
            meta = f.metadata
            value = getattr(self, f.name)
            if "choices" in meta:
                if value not in meta["choices"]:
                    raise ParameterError(
                        f"{self._group}.{f.name} = {value!r} is not one of "
                        f"{sorted(meta['choices'])} ({meta['doc']})")
                continue
            if value is None and meta.get("derived"):
                continue
            object.__setattr__(self, f.name, check_field(f"{self._group}.{f.name}", value, meta))
        self._check()

    def _check(self):
        """Cross-field checks of the group (overridden where needed)."""

    def _fail(self, name, value, why):
        raise ParameterError(f"{self._group}.{name} = {value!r}: {why}")

    def as_dict(self):
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class Mechanism(_Group):
    """Four-bar linkage of Figure 2 (Eqs. 1-2).

    Coordinates: origin at B, x axis along B->O.  C = O - L1 (cos(beta0 - theta),
    sin(beta0 - theta)), A = B - L3 (cos phi, sin phi), E = B + L5 (cos alpha,
    -sin alpha); the cylinder runs from E to A.
    """

    _group = "mechanism"
    L1: float = _p(3.27, "m", "length of link CO (on the load)")
    L2: float = _p(4.06, "m", "length of the coupler AC")
    L3: float = _p(3.11, "m", "length of the rocker AB")
    L4: float = _p(1.79, "m", "length of the ground link BO")
    beta0: float = _p(2.716, "rad", "angle BOC at theta = 0", lo=0.0, hi=math.pi)
    L5: float = _p(6.48, "m", "distance BE from the rocker pivot to the cylinder base")
    alpha: float = _p(0.602, "rad", "angle OBE", lo=-math.pi, hi=math.pi)
    # None is replaced by the derived length in __post_init__: a float once constructed
    L6: float = field(default=None, metadata=dict(  # type: ignore[assignment]
        unit="m", doc="initial (retracted) cylinder length |AE| at theta = 0; "
        "None derives it so that x_p(0) = 0", lo=0.0, hi=_INF, lo_open=True,
        hi_open=True, derived=True))

    def _check(self):
        from . import kinematics
        geo = np.array([self.L1, self.L2, self.L3, self.L4, self.beta0, self.L5,
                        self.alpha, 0.0])
        thetas = np.linspace(kinematics.THETA_CHECK_MIN, kinematics.THETA_CHECK_MAX, 361)
        margin = min(kinematics.closure_margin(t, geo) for t in thetas)
        if not margin > kinematics.CLOSURE_MARGIN_MIN:
            raise ParameterError(
                f"mechanism geometry does not close over theta in "
                f"[{math.degrees(thetas[0]):.0f}, {math.degrees(thetas[-1]):.0f}] deg: "
                f"min (a^2 + b^2 - c^2)/L3^2 = {margin:.3g}, must exceed "
                f"{kinematics.CLOSURE_MARGIN_MIN:g} "
                f"(L1={self.L1}, L2={self.L2}, L3={self.L3}, L4={self.L4}, beta0={self.beta0})")
        length0 = kinematics.cylinder_length(0.0, geo)
        if self.L6 is None:
            object.__setattr__(self, "L6", float(length0))
        elif abs(self.L6 - length0) > 1e-9:
            self._fail("L6", self.L6, f"must equal |AE| at theta = 0 = {length0!r} m "
                       "(x_p(0) = 0); omit it to derive it")
        geo[7] = self.L6
        taus = np.array([kinematics.lever_arm(t, geo)[0] for t in thetas])
        if not np.all(taus > 0.0):
            bad = math.degrees(thetas[np.argmin(taus)])
            raise ParameterError(
                f"mechanism geometry: x_p is not strictly increasing (tau = dx_p/dtheta "
                f"<= 0 near theta = {bad:.1f} deg)")

    @property
    def geometry(self) -> np.ndarray:
        """The geometry vector [L1, L2, L3, L4, beta0, L5, alpha, L6]."""
        return np.array([self.L1, self.L2, self.L3, self.L4, self.beta0, self.L5,
                         self.alpha, self.L6])


@dataclass(frozen=True)
class Load(_Group):
    """The erected load and its friction (Eq. 3)."""

    _group = "load"
    m: float = _p(10_000.0, "kg", "mass of the erection load (Table 1)")
    J: float = _p(2.61e5, "kg m^2", "rotational inertia of the load about O (Table 1)")
    L8: float = _p(4.4, "m", "distance GO from the pivot to the centre of mass")
    beta2: float = _p(-0.15, "rad", "angle COG of the centre of mass", lo=-math.pi / 2,
                      hi=math.pi / 2)
    g: float = _p(9.81, "m/s^2", "gravitational acceleration")
    B: float = _nonneg(8e4, "N m s/rad", "viscous friction coefficient (Table 1)")
    A_f: float = _nonneg(3500.0, "N m", "Coulomb friction amplitude (Table 1)")
    eps_f: float = _p(2e-3, "rad/s", "width of the Coulomb shape S_f = tanh(theta_dot/eps_f)")

    def _check(self):
        if self.m * self.L8 ** 2 >= self.J:
            self._fail("J", self.J, f"must exceed m L8^2 = {self.m * self.L8 ** 2:g} kg m^2 "
                       "(parallel-axis theorem)")


@dataclass(frozen=True)
class Cylinder(_Group):
    """The two identical two-stage telescopic cylinders (Eqs. 12-13).

    ``stroke1`` is the paper's l_s; the second stage extends relative to the
    first.  ``Fc1, Fc2, bv1, bv2`` are the seal frictions F_r1, F_r2 of Eq. 9,
    which the controllers do not know.
    """

    _group = "cylinder"
    A1Z: float = _p(2.69e-2, "m^2", "piston-side area of the first stage (Table 1)")
    A1F: float = _p(6.8e-3, "m^2", "rod-side (annulus) area of the first stage (Table 1)")
    A2Z: float = _p(1.43e-2, "m^2", "piston-side area of the second stage (Table 1)")
    A2F: float = _p(4.8e-3, "m^2", "rod-side (annulus) area of the second stage (Table 1)")
    stroke1: float = _p(2.442, "m", "stroke of the first stage, l_s (Table 1)")
    # None is replaced by the derived stroke when a Parameters is built: a float there
    stroke2: float = field(default=None, metadata=dict(  # type: ignore[assignment]
        unit="m", doc="stroke of the second stage; None derives it so that the full "
        "stroke ends at theta = 90 deg", lo=0.0, hi=_INF, lo_open=True, hi_open=True,
        derived=True))
    V0Z: float = _p(1.075e-4, "m^3", "piston-side dead volume (Table 1)")
    V0F: float = _p(2.83e-2, "m^3", "rod-side volume when retracted (Table 1)")
    V_line: float = _nonneg(1e-3, "m^3", "volume of the line between the pump and each "
                            "chamber (not in Table 1)")
    m_stage: float = _p(200.0, "kg", "moving mass of the first-stage sleeve")
    Fc1: float = _nonneg(2500.0, "N", "Coulomb seal friction of cylinder 1")
    Fc2: float = _nonneg(1800.0, "N", "Coulomb seal friction of cylinder 2")
    bv1: float = _nonneg(8000.0, "N s/m", "viscous seal friction of cylinder 1")
    bv2: float = _nonneg(6000.0, "N s/m", "viscous seal friction of cylinder 2")
    eps_v: float = _p(2e-3, "m/s", "width of the smooth sign of the seal friction")

    def _check(self):
        if not self.A1Z > self.A2Z:
            self._fail("A2Z", self.A2Z, f"second stage must be smaller than the first "
                       f"(A2Z < A1Z = {self.A1Z})")
        if not self.A1F > self.A2F:
            self._fail("A2F", self.A2F, f"must be < A1F = {self.A1F}")
        if not self.A1Z > self.A1F:
            self._fail("A1F", self.A1F, f"must be < A1Z = {self.A1Z}")
        if not self.A2Z > self.A2F:
            self._fail("A2F", self.A2F, f"must be < A2Z = {self.A2Z}")


@dataclass(frozen=True)
class Pump(_Group):
    """Motor-driven fixed-displacement pump of each cylinder (Eq. 17)."""

    _group = "pump"
    D_p: float = _p(1.8e-4, "m^3/rev", "pump displacement (Table 1)")
    k_w: float = _p(300.0, "rpm/V", "motor speed per volt of command (Table 1)")
    C_p: float = _nonneg(2.56e-11, "m^3/(s Pa)", "pump leakage coefficient (Table 1)")
    u_max: float = _p(10.0, "V", "command saturation |u| <= u_max (3000 rpm)")
    eps_u: float = _p(0.05, "V", "width of the smooth saturation of u")


#: Conductances and replenish gain of each hydraulic circuit (fluid.circuit), used
#: for the fields left at None.  "charged": the circuit as built (docs/model.md
#: Section 4): charge check valves of 1e-8 m^3/(s Pa) (the largest area-mismatch
#: flow, 5e-3 m^3/s = 300 L/min in case 2, at 0.5 MPa) on both lines and a shuttle
#: of the same size tying the low line to the charge circuit; no Eq. 15 source.
#: "ideal": the paper's three-way valve of Eq. 15 (a flow source, not passive) with
#: the weak shuttle tie of the earlier plant and no check valves.
CIRCUIT_PRESETS = {
    "charged": {"G_charge": 1e-8, "G_shuttle": 1e-8, "replenish": 0.0, "P_shift": 5e5},
    "ideal": {"G_charge": 0.0, "G_shuttle": 3e-11, "replenish": 1.0, "P_shift": 0.0},
}


def _preset(unit, doc, hi=_INF):
    return field(default=None, metadata=dict(
        unit=unit, doc=doc + "; None takes the value of fluid.circuit's preset", lo=0.0,
        hi=hi, lo_open=False, hi_open=hi == _INF, derived=True))


@dataclass(frozen=True)
class Fluid(_Group):
    """Oil, leakage and the valves of the charge circuit (Eqs. 12-16).

    ``circuit`` selects how the area-mismatch flow of the single-rod cylinder
    reaches the closed circuit: "charged" (default) is the circuit as built --
    a charge circuit held at P_charge (charge pump and charge relief, or an
    accumulator) feeding each line through a check valve while that line is
    below P_charge, a shuttle valve tying the lower-pressure line to the
    charge circuit (in below, out above P_charge), relief valves to tank and
    anti-cavitation checks from tank; every valve is a conductance whose flow
    has the sign of its pressure drop, so the circuit is passive.  "ideal" is
    the paper's three-way valve of Eq. 15, which feeds the kinematic mismatch
    flow whatever the chamber pressure: a flow source, NOT passive (it injects
    energy whenever the rod side is above the charge pressure).
    """

    _group = "fluid"
    beta_e: float = _p(7e8, "Pa", "effective bulk modulus (Table 1)")
    C_t: float = _nonneg(4.82e-13, "m^3/(s Pa)", "internal leakage of a cylinder (Table 1)")
    P_relief: float = _p(21e6, "Pa", "relief-valve cracking pressure (absolute)")
    G_relief: float = _nonneg(1e-8, "m^3/(s Pa)", "relief-valve flow gain above cracking")
    P_charge: float = _p(1.0e6, "Pa", "charge pressure (absolute) held by the charge circuit")
    G_shuttle: float = _preset("m^3/(s Pa)", "conductance of the shuttle valve tying the "
                               "lower-pressure line to the charge circuit")
    P_min: float = _p(1.0e5, "Pa", "tank pressure (absolute) feeding the anti-cavitation checks")
    G_makeup: float = _nonneg(2e-7, "m^3/(s Pa)", "anti-cavitation check-valve conductance")
    replenish: float = _preset("-", "fraction of the area-mismatch flow Q_c1, Q_c2 the ideal "
                               "three-way valve of Eq. 15 supplies (1 = paper; 'ideal' only)",
                               hi=1.0)
    eps_p: float = _p(1e5, "Pa", "pressure width of the smoothed valves")
    eps_sm: float = _p(1e-3, "m/s", "velocity width of the smoothed sm(.) of Eq. 16")
    G_charge: float = _preset("m^3/(s Pa)", "conductance of each charge check valve (charge "
                              "circuit into a line below P_charge)")
    P_shift: float = _preset("Pa", "pressure difference at which the spring-centred shuttle "
                             "connects the lower-pressure line (centred: both blocked)")
    circuit: str = field(default="charged", metadata=dict(
        doc="replenishment circuit: 'charged' (check valves and shuttle to a charge "
        "circuit, passive) or 'ideal' (the paper's Eq. 15 flow source, not passive)",
        choices=("charged", "ideal")))

    def _check(self):
        for name, value in CIRCUIT_PRESETS[self.circuit].items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        if not self.P_min < self.P_charge < self.P_relief:
            self._fail("P_charge", self.P_charge,
                       f"need P_min ({self.P_min}) < P_charge < P_relief ({self.P_relief})")
        if self.circuit == "charged" and self.replenish != 0.0:
            self._fail("replenish", self.replenish, "the Eq. 15 flow source exists only in "
                       "fluid.circuit = 'ideal' (the charged circuit is passive)")


@dataclass(frozen=True)
class Charge(_Group):
    """The charge supply of each cylinder's closed circuit (docs/model.md, Section 4).

    ``supply = "limited"`` (default): each circuit has its own fixed-displacement
    charge pump on a constant-speed motor, delivering displacement x speed / 60
    from tank into a charge node of oil volume ``volume`` whose pressure P_c is
    a state (P_c1, P_c2); the charge relief to tank is set so that it passes
    the whole charge flow at fluid.P_charge, and an optional gas accumulator
    (``acc_volume`` > 0) buffers the node.  The charge check valves and the
    shuttle of fluid.circuit = "charged" draw on P_c, so the flow they give
    the lines is limited by what the pump and the accumulator supply; below
    that the anti-cavitation checks feed the lines from tank.
    ``supply = "unlimited"``: the earlier idealisation, a stiff source at
    fluid.P_charge that delivers any flow (the valves see P_charge; the unused
    states P_c relax to it at the rate beta_e G_cr / volume, so that the
    linear models carry no spurious integrator, and store no energy).
    """

    _group = "charge"
    supply: str = field(default="limited", metadata=dict(
        doc="charge supply: 'limited' (charge pump, relief, optional accumulator; P_c a "
        "state) or 'unlimited' (the earlier stiff source at P_charge, any flow)",
        choices=("limited", "unlimited")))
    displacement: float = _p(2.7e-5, "m^3/rev", "displacement of each charge pump "
                             "(15 % of pump.D_p)")
    speed: float = _p(3000.0, "rpm", "constant speed of the charge pump's motor")
    relief_ratio: float = _p(1.0 / 0.15, "-", "flow of the fully open charge relief at "
                             "fluid.P_charge, in charge-pump flows (its opening is set to "
                             "pass the pump's flow there)", lo=1.0)
    volume: float = _p(1e-3, "m^3", "oil volume of each charge circuit (lines, filter, "
                       "manifold) besides the accumulator")
    acc_volume: float = _nonneg(0.0, "m^3", "gas volume of each charge accumulator at its "
                                "precharge (0 = no accumulator)")
    acc_precharge: float = _p(0.7e6, "Pa", "precharge pressure (absolute) of the accumulator "
                              "gas (below fluid.P_charge)")
    acc_exponent: float = _p(1.4, "-", "polytropic exponent of the accumulator gas "
                             "(1 isothermal, 1.4 adiabatic nitrogen)", lo=1.0, hi=5.0 / 3.0,
                             lo_open=False, hi_open=False)

    @property
    def flow(self):
        """Flow of each charge pump [m^3/s] (limited supply)."""
        return self.displacement * self.speed / 60.0


@dataclass(frozen=True)
class Collision(_Group):
    """Inter-stage Hertz contact with hysteresis damping (Eqs. 4-6)."""

    _group = "collision"
    K_a: float = _p(1e10, "N/m^n", "contact stiffness of the retracted stops (S_a)")
    K_b: float = _p(1e10, "N/m^n", "contact stiffness of the extended stops (S_b)")
    n: float = _p(1.5, "-", "Hertz exponent", lo=1.0, hi=3.0, lo_open=False, hi_open=False)
    C_r: float = _p(0.6, "-", "Newton's coefficient of restitution", lo=0.0, hi=1.0,
                    hi_open=False)
    law: str = field(default="paper", metadata=dict(
        doc="hysteresis factor: 'paper' (Eq. 6) or 'exact' (calibrated to C_r)",
        choices=("paper", "exact")))
    v0_min: float = _p(3e-3, "m/s", "floor on the remembered impact speed in D (Eq. 6)")
    tau_v0: float = _p(2e-3, "s", "time constant with which the impact-speed memory "
                       "follows the approach speed out of contact")
    eps_d: float = _p(1e-6, "m", "penetration width of the contact gate of the memory")


@dataclass(frozen=True)
class Twist(_Group):
    """Unbalanced rotation of the load between the cylinders (Eqs. 7-11)."""

    _group = "twist"
    l1: float = _p(1.3, "m", "distance |GD1| from the centre of mass to cylinder 1")
    l2: float = _p(1.1, "m", "distance |GD2| from the centre of mass to cylinder 2")
    l: float = _p(2.4, "m", "distance |D1D2| between the cylinders, l = l1 + l2")
    psi: float = _p(0.35, "rad", "angle of the thrust to the load axis", lo=0.0,
                    hi=math.pi / 2)
    J1: float = _p(2.0e4, "kg m^2", "inertia of the twist omega1 about G")
    J2: float = _p(2.0e4, "kg m^2", "inertia of the twist omega2 about G")
    K_w1: float = _p(2.0e7, "N m/rad", "rotational stiffness of omega1")
    K_w2: float = _p(3.0e7, "N m/rad", "rotational stiffness of omega2")
    c_w1: float = _nonneg(2.5e4, "N m s/rad", "structural damping of omega1 (2 %)")
    c_w2: float = _nonneg(3.1e4, "N m s/rad", "structural damping of omega2 (2 %)")

    def _check(self):
        if abs(self.l1 + self.l2 - self.l) > 1e-9 * self.l:
            self._fail("l", self.l, f"must equal l1 + l2 = {self.l1 + self.l2!r} m")


@dataclass(frozen=True)
class Disturbance(_Group):
    """The external moment d(t) = amplitude sin(omega t) of Section 4."""

    _group = "disturbance"
    amplitude: float = _nonneg(5e4, "N m", "amplitude of d(t)")
    omega: float = _nonneg(1.0, "rad/s", "angular frequency of d(t)")


@dataclass(frozen=True)
class Faults(_Group):
    """Faults of the plant's hydraulics (all 1 = healthy, the default).

    Factors on the healthy values, per cylinder k: the internal leakage of
    cylinder k is ``leak_k * fluid.C_t`` and the displacement of its pump
    ``pump_k * pump.D_p``.  Only the true plant carries them: the
    controllers' nominal model (:func:`erectctl.nominal_parameters`) resets
    them to 1, as the controllers do not know about a fault.
    """

    _group = "faults"
    leak1: float = _nonneg(1.0, "-", "factor on the internal leakage C_t of cylinder 1 "
                           "(1 = healthy)")
    leak2: float = _nonneg(1.0, "-", "factor on the internal leakage C_t of cylinder 2 "
                           "(1 = healthy)")
    pump1: float = _nonneg(1.0, "-", "factor on the displacement D_p of pump 1 (1 = healthy, "
                           "0 = stuck)", hi=1.0)
    pump2: float = _nonneg(1.0, "-", "factor on the displacement D_p of pump 2 (1 = healthy, "
                           "0 = stuck)", hi=1.0)


#: The parameter groups by name: the fields of :class:`Parameters` and their classes.
GROUPS = {"mechanism": Mechanism, "load": Load, "cylinder": Cylinder, "pump": Pump,
           "fluid": Fluid, "collision": Collision, "twist": Twist,
           "disturbance": Disturbance, "faults": Faults, "charge": Charge}


def _make_group(name, cls, value):
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise ParameterError(f"{name} must be a table of parameters, got "
                             f"{type(value).__name__}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ParameterError(f"unknown parameter(s) {', '.join(name + '.' + u for u in unknown)}"
                             f"; known: {', '.join(sorted(known))}")
    return cls(**value)


@dataclass(frozen=True)
class Parameters:
    """All physical parameters of the plant, grouped by component.

    Parameters
    ----------
    mechanism, load, cylinder, pump, fluid, collision, twist, disturbance, faults, charge
        The groups; each may be given as an instance or as a dict of fields.

    Raises
    ------
    ParameterError
        For any value outside its range, an unknown key, a wrong type, or
        inconsistent groups (e.g. a rod chamber too small for the stroke).
    """

    mechanism: Mechanism = field(default_factory=Mechanism)
    load: Load = field(default_factory=Load)
    cylinder: Cylinder = field(default_factory=Cylinder)
    pump: Pump = field(default_factory=Pump)
    fluid: Fluid = field(default_factory=Fluid)
    collision: Collision = field(default_factory=Collision)
    twist: Twist = field(default_factory=Twist)
    disturbance: Disturbance = field(default_factory=Disturbance)
    faults: Faults = field(default_factory=Faults)
    charge: Charge = field(default_factory=Charge)

    def __post_init__(self):
        for name, cls in GROUPS.items():
            object.__setattr__(self, name, _make_group(name, cls, getattr(self, name)))
        self._check()
        from . import packing as layout
        vector = layout.pack(self)
        vector.flags.writeable = False
        object.__setattr__(self, "_packed", vector)

    def _check(self):
        from . import kinematics
        cyl = self.cylinder
        geo = self.mechanism.geometry
        full = float(kinematics.cylinder_extension(math.pi / 2, geo))
        if cyl.stroke2 is None:
            stroke2 = full - cyl.stroke1
            if not stroke2 > 0:
                raise ParameterError(
                    f"cylinder.stroke1 = {cyl.stroke1!r} m is longer than the whole "
                    f"stroke x_p(90 deg) = {full:.4f} m")
            cyl = dataclasses.replace(cyl, stroke2=stroke2)
            object.__setattr__(self, "cylinder", cyl)
        xs = np.linspace(0.0, math.pi / 2, 181)
        xp = np.array([kinematics.cylinder_extension(t, geo) for t in xs])
        mid = np.interp(cyl.stroke1, xp, xs)
        if not math.radians(20) < mid < math.radians(70):
            raise ParameterError(
                f"cylinder.stroke1 = {cyl.stroke1!r} m: the stage change falls at "
                f"theta = {math.degrees(mid):.1f} deg, must be mid-erection (20-70 deg)")
        vf_end = cyl.V0F + cyl.V_line - cyl.A1F * cyl.stroke1 - cyl.A2F * cyl.stroke2
        if not vf_end > 0:
            raise ParameterError(
                f"cylinder.V0F = {cyl.V0F!r} m^3 is too small: the rod chamber would "
                f"reach {vf_end:.3g} m^3 at full stroke (must stay positive)")
        if self.fluid.P_relief * cyl.A2Z < 1.0:
            raise ParameterError("fluid.P_relief is too low to produce any thrust")
        self._check_charge()

    def _check_charge(self):
        ch, fl = self.charge, self.fluid
        if ch.supply != "limited":
            return
        if ch.acc_volume > 0.0 and not fl.P_min < ch.acc_precharge < fl.P_charge:
            raise ParameterError(
                f"charge.acc_precharge = {ch.acc_precharge!r} Pa: need fluid.P_min "
                f"({fl.P_min!r}) < acc_precharge < fluid.P_charge ({fl.P_charge!r})")

    # -- construction helpers --------------------------------------------
    def replace(self, **groups: object) -> "Parameters":
        """A copy with some fields of some groups changed.

        The derived fields (``mechanism.L6``, ``cylinder.stroke2``) are derived
        again unless given: a new geometry keeps x_p(0) = 0 and the full stroke
        ending at 90 deg.

        Examples
        --------
        >>> Parameters().replace(load={"m": 9000.0}).load.m
        9000.0
        """
        new: dict[str, Any] = {}
        for name, change in groups.items():
            if name not in GROUPS:
                raise ParameterError(f"unknown parameter group {name!r}; known: "
                                     f"{', '.join(GROUPS)}")
            current = getattr(self, name)
            if isinstance(change, GROUPS[name]):
                new[name] = change
                continue
            if not isinstance(change, dict):
                raise ParameterError(f"{name} must be given as a dict of fields")
            data = current.as_dict()
            unknown = sorted(set(change) - set(data))
            if unknown:
                raise ParameterError(f"unknown parameter(s) "
                                     f"{', '.join(name + '.' + u for u in unknown)}")
            data.update(change)
            for derived in ("L6", "stroke2"):
                if derived in data and derived not in change:
                    data[derived] = None
            if name == "fluid" and "circuit" in change:
                for derived in CIRCUIT_PRESETS[change["circuit"]]:
                    if derived not in change:
                        data[derived] = None
            new[name] = GROUPS[name](**data)
        if "mechanism" in new and "cylinder" not in new:
            # None: derive the second stroke again from the new geometry
            new["cylinder"] = dataclasses.replace(
                self.cylinder, stroke2=None)  # type: ignore[arg-type]
        return dataclasses.replace(self, **new)

    def as_dict(self) -> dict[str, dict[str, object]]:
        """Nested dict ``{group: {field: value}}``."""
        return {name: getattr(self, name).as_dict() for name in GROUPS}

    @classmethod
    def from_dict(cls, data: Mapping[str, Mapping[str, object]]) -> "Parameters":
        """Build from a nested dict; missing fields take their defaults."""
        if not isinstance(data, dict):
            raise ParameterError(f"parameters must be a table, got {type(data).__name__}")
        unknown = sorted(set(data) - set(GROUPS))
        if unknown:
            raise ParameterError(f"unknown parameter group(s) {', '.join(unknown)}; "
                                 f"known: {', '.join(GROUPS)}")
        return cls(**{name: _make_group(name, GROUPS[name], dict(value))
                      if isinstance(value, dict) else _make_group(name, GROUPS[name], value)
                      for name, value in data.items()})

    # -- TOML ----------------------------------------------------------------
    @classmethod
    def from_toml(cls, path_or_text: str | os.PathLike[str]) -> "Parameters":
        """Read a parameter set from a TOML file (or a TOML string).

        Parameters
        ----------
        path_or_text : str or os.PathLike
            A path (any ``PathLike``, or a ``str`` naming an existing file or
            containing none of newline, ``=``, ``[``, ``#``), else TOML text.

        Raises
        ------
        ParameterError
            Malformed TOML (also a file that is not UTF-8 text, is nested too
            deeply or is larger than :data:`MAX_TOML_BYTES`), unknown keys,
            wrong types or out-of-range values.
        """
        text = _read_text(path_or_text)
        return cls.from_dict(parse_toml(text, "TOML parameter file"))

    def to_toml(self, path: str | os.PathLike[str] | None = None) -> str:
        """Write the parameter set as TOML; returns the text.

        Floats are written with ``repr`` so that ``from_toml(to_toml())`` is
        exact.  With ``path``, the file is written atomically
        (:func:`erectctl._io.atomic_write_text`): a reader sees the old file
        or the new one, never a part.
        """
        lines = ["# erectctl parameter set, SI units", ""]
        for name in GROUPS:
            group = getattr(self, name)
            lines.append(f"[{name}]")
            for f in fields(group):
                value = getattr(group, f.name)
                lines.append(f"{f.name} = {_toml_value(value)}  # [{f.metadata['unit']}] "
                             f"{f.metadata['doc']}" if "unit" in f.metadata else
                             f"{f.name} = {_toml_value(value)}  # {f.metadata['doc']}")
            lines.append("")
        text = "\n".join(lines)
        if path is not None:
            atomic_write_text(path, text)
        return text

    # -- numeric view ----------------------------------------------------------
    def packed(self) -> np.ndarray:
        """The float64 parameter vector read by the equation functions.

        The layout is :data:`erectctl.model.packing.PLANT_FIELDS`.  This is
        the one accessor of the vector: it returns a writable copy, and the
        vector the object holds is read-only, so no caller can change a
        frozen parameter set through it.
        """
        # set in __post_init__ (object.__setattr__ of a frozen dataclass, not a field)
        return self._packed.copy()  # type: ignore[attr-defined]


#: Largest parameter file :meth:`Parameters.from_toml` reads [bytes].
MAX_TOML_BYTES = 1 << 20


def read_text_file(path, what="parameter file", max_bytes=MAX_TOML_BYTES):
    """The text of a UTF-8 file of at most ``max_bytes`` bytes.

    Raises
    ------
    ParameterError
        If the file cannot be read, is larger than ``max_bytes``, or is not
        UTF-8 text (a binary file); the message names the file.
    """
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ParameterError(f"cannot read {what} {str(path)!r}: "
                             f"{exc.strerror or exc}") from None
    except ValueError as exc:                      # e.g. a NUL byte in the name
        raise ParameterError(f"cannot read {what} {str(path)!r}: {exc}") from None
    if len(data) > max_bytes:
        raise ParameterError(f"{what} {str(path)!r} is larger than {max_bytes} bytes; "
                             f"a parameter file is a short TOML text")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{what} {str(path)!r} is not UTF-8 text (byte "
                             f"0x{data[exc.start]:02x} at offset {exc.start}); expected TOML"
                             ) from None


def parse_toml(text, source="parameter file"):
    """The table of a TOML text; ParameterError (naming ``source``) if it is malformed.

    Besides syntax errors this refuses texts nested too deeply for the
    parser and texts longer than :data:`MAX_TOML_BYTES`.
    """
    if len(text) > MAX_TOML_BYTES:
        raise ParameterError(f"{source}: longer than {MAX_TOML_BYTES} characters")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(f"{source}: malformed TOML: nested too deeply") from None


def _read_text(path_or_text):
    import os
    is_path = isinstance(path_or_text, os.PathLike) or (
        isinstance(path_or_text, str) and "\0" not in path_or_text and (
            os.path.isfile(path_or_text)
            or not any(mark in path_or_text for mark in ("\n", "=", "[", "#"))))
    if is_path:
        return read_text_file(path_or_text)
    if isinstance(path_or_text, str):
        return path_or_text
    raise ParameterError(f"expected a path or TOML text, got {type(path_or_text).__name__}")


def _toml_value(value):
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(float(value))


def describe(params: Parameters | None = None) -> list[tuple[str, str, object, str, str, str]]:
    """Rows ``(group, field, value, unit, meaning, range)`` of a parameter set."""
    params = resolve_parameters(params)
    rows = []
    for name in GROUPS:
        group = getattr(params, name)
        for f in fields(group):
            meta = f.metadata
            rng = "{" + ", ".join(meta["choices"]) + "}" if "choices" in meta else _range_text(meta)
            rows.append((name, f.name, getattr(group, f.name), meta.get("unit", "-"),
                         meta["doc"], rng))
    return rows


def check_parameters(name: str, value: object, allow_none: bool = True) -> Parameters | None:
    """``value`` if it is a :class:`erectctl.Parameters` (or None).

    A dict or a file name is refused with a message that says how to make
    one (``Parameters.from_dict``, ``Parameters.from_toml``).
    """
    if value is None and allow_none:
        return None
    if isinstance(value, Parameters):
        return value
    hint = ""
    if isinstance(value, dict):
        hint = "; build one with erectctl.Parameters.from_dict(...)"
    elif isinstance(value, str) or hasattr(value, "__fspath__"):
        hint = "; read a file with erectctl.Parameters.from_toml(path)"
    raise ParameterError(f"{name} = {value!r:.80} has type {type(value).__name__}; expected "
                         f"an erectctl.Parameters{hint}")


def resolve_parameters(params: object = None, name: str = "params") -> Parameters:
    """The plant parameters of an entry point: ``params`` checked, or the defaults.

    Every public function that takes ``params=None`` resolves it here, so
    the default and the type check are written once.

    Parameters
    ----------
    params : Parameters, optional
        The plant's parameters; None gives :class:`Parameters` ().
    name : str
        The argument's name in the caller, for the error message.

    Returns
    -------
    Parameters

    Raises
    ------
    ParameterError
        ``params`` is neither None nor a :class:`Parameters`.
    """
    params = check_parameters(name, params)
    return Parameters() if params is None else params
