"""The controller protocol: a control law defined once, run by every engine.

A controller is a compiled *law* with named parameters, states,
measurements and outputs (:class:`Controller`).  The law is one plain numba
function with the fixed signature

    law(t, xc, ref, meas, cp, y, dxc) -> None

* ``t`` [s]: time;
* ``xc``: the controller's own states (:attr:`Controller.states`);
* ``ref``: the reference [x1d, dx1d, ddx1d, dddx1d] [rad, rad/s, rad/s^2, rad/s^3];
* ``meas``: the measured signals the controller declared
  (:attr:`Controller.measurements`, a subset of
  :data:`erectctl.model.sensors.MEASUREMENT_NAMES`), in that order;
* ``cp``: its parameter vector (:attr:`Controller.parameters`);
* ``y``: written by the law: its outputs (:attr:`Controller.outputs`), the
  pump commands ``u1``, ``u2`` [V] first;
* ``dxc``: written by the law: the time derivative of ``xc``.

The law must write every entry of ``y`` and ``dxc`` and nothing else (it is
called several times per step; memory belongs in ``xc``).  From one
:class:`Controller`, :func:`erectctl.controller` builds the python-control
block (inputs: the reference and the measurements; outputs and states by
name; parameters under the block's key), :func:`erectctl.simulate` runs it
on the compiled engine (continuous, or sampled with ``sample_time``), and
:func:`erectctl.analysis.linearize` linearizes its loop at a hold.  The
paper's four controllers are defined the same way
(:mod:`erectctl.controllers.paper`).

Example: a PI controller on the mean angle error with cross-coupling of the
two extensions (``examples/pi_cross_coupling.py`` is the full version)::

    import erectctl
    from erectctl import njit

    @njit
    def pi_cc(t, xc, ref, meas, cp, y, dxc):
        kp, ki, kc = cp[0], cp[1], cp[2]
        e = ref[0] - meas[0]                     # angle error [rad]
        s = meas[1] - meas[2]                    # xp1 - xp2 [m]
        y[0] = kp * e + ki * xc[0] - kc * s      # u1 [V]
        y[1] = kp * e + ki * xc[0] + kc * s      # u2 [V]
        dxc[0] = e

    ctrl = erectctl.Controller("PI-CC", pi_cc,
                               parameters={"kp": 40.0, "ki": 80.0, "kc": 300.0},
                               measurements=("theta", "xp1", "xp2"), states=("int_e",))
    result = erectctl.simulate(ctrl, case=1)

Layer: controllers.
"""

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numba
import numpy as np
from numba import types
from numpy.typing import ArrayLike
from numba.core.registry import CPUDispatcher

from ..errors import ParameterError
from ..model.dynamics import INPUT_NAMES, OUTPUT_NAMES, STATE_NAMES
from ..model.sensors import MEASUREMENT_NAMES

__all__ = ["Controller", "LAW_TYPE", "REFERENCE_NAMES", "MEASUREMENT_NAMES", "RESERVED_NAMES",
           "law_signature", "is_law", "check_output_names", "check_law_bounds", "PROBE_TAIL"]

#: The reference a law receives, in order.
REFERENCE_NAMES = ("x1d", "dx1d", "ddx1d", "dddx1d")

_VEC = types.float64[::1]
#: The numba signature every law has (first-class function type).
law_signature = types.void(types.float64, _VEC, _VEC, _VEC, _VEC, _VEC, _VEC)
LAW_TYPE = types.FunctionType(law_signature)

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _names(what, values, owner):
    if isinstance(values, str) or not isinstance(values, (tuple, list)):
        raise ParameterError(f"{owner}: {what} must be a tuple of names, got {values!r}")
    values = tuple(values)
    for v in values:
        if not isinstance(v, str) or not _NAME.match(v):
            raise ParameterError(f"{owner}: {what} entry {v!r} is not a valid signal name "
                                 "(letters, digits and _, not starting with a digit)")
    dup = sorted({v for v in values if values.count(v) > 1})
    if dup:
        raise ParameterError(f"{owner}: {what} has duplicate names {dup}")
    return values


def is_law(law):
    """True if ``law`` can be a controller's law: a numba dispatcher, or any Python
    function when numba's JIT is disabled (``NUMBA_DISABLE_JIT=1``: ``njit`` then
    returns the function itself, which every engine runs as Python)."""
    if isinstance(law, CPUDispatcher):
        return True
    return bool(numba.config.DISABLE_JIT) and callable(law)


def _check_name(name):
    """The owner label of the messages, after checking the controller's name."""
    if not isinstance(name, str) or not name.strip():
        raise ParameterError(f"controller name must be a non-empty string, got {name!r}")
    return f"controller {name!r}"


def _check_law(owner, law):
    if not is_law(law):
        raise ParameterError(f"{owner}: law must be a numba-compiled function (decorate "
                             f"it with erectctl.njit), got {type(law).__name__}")


def _check_parameters(owner, params, parameter_names):
    """(read-only vector, names) of the parameters given as a dict or a vector."""
    if isinstance(params, dict):
        names = _names("parameter names", tuple(params), owner)
        values = [params[k] for k in names]
    else:
        values = params
        if parameter_names is None:
            names = tuple(f"p{i}" for i in range(len(np.atleast_1d(params))))
        else:
            names = tuple(parameter_names)
    try:
        cp = np.array(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ParameterError(f"{owner}: parameters must be real numbers, got "
                             f"{values!r}") from None
    if len(names) != cp.size:
        raise ParameterError(f"{owner}: {cp.size} parameters but {len(names)} names")
    bad = [n for n, v in zip(names, cp) if not math.isfinite(v)]
    if bad:
        raise ParameterError(f"{owner}: parameter(s) {bad} are not finite")
    cp.setflags(write=False)
    return cp, names


def _check_measurements(owner, measurements):
    meas = _names("measurements", measurements, owner)
    unknown = [m for m in meas if m not in MEASUREMENT_NAMES]
    if unknown:
        raise ParameterError(f"{owner}: unknown measurement(s) {unknown}; a controller "
                             f"may read {', '.join(MEASUREMENT_NAMES)}")
    return meas


def _check_states(owner, states):
    states = _names("states", states, owner)
    clash = sorted(set(states) & set(STATE_NAMES))
    if clash:
        raise ParameterError(f"{owner}: state names {clash} are plant states; choose "
                             f"other names")
    return states


def _check_outputs(owner, outputs):
    outputs = _names("outputs", outputs, owner)
    if outputs[:2] != ("u1", "u2"):
        raise ParameterError(f"{owner}: outputs must start with 'u1', 'u2' (the pump "
                             f"commands [V]), got {outputs!r}")
    return outputs


def _check_x0(owner, x0_given, states):
    x0 = np.zeros(len(states)) if x0_given is None else np.array(x0_given, dtype=float)
    if x0.shape != (len(states),) or not np.all(np.isfinite(x0)):
        raise ParameterError(f"{owner}: x0 must be {len(states)} finite numbers, got "
                             f"{x0_given!r}")
    x0.setflags(write=False)
    return x0


def _check_scales(owner, given, states):
    scales = np.ones(len(states)) if given is None else np.array(given, dtype=float)
    if scales.shape != (len(states),) or not np.all(scales > 0) \
            or not np.all(np.isfinite(scales)):
        raise ParameterError(f"{owner}: state_scales must be {len(states)} positive "
                             f"numbers, got {given!r}")
    scales.setflags(write=False)
    return scales


def _check_hold_state(owner, hold_state):
    if hold_state is not None and not callable(hold_state):
        raise ParameterError(f"{owner}: hold_state must be callable")


def _check_linear_states(owner, given, states):
    keep = states if given is None else _names("linear_states", given, owner)
    extra = [s for s in keep if s not in states]
    if extra:
        raise ParameterError(f"{owner}: linear_states {extra} are not states")
    return keep


@dataclass(frozen=True, eq=False)
class Controller:
    """A control law with its parameters, states, measurements and outputs.

    Parameters
    ----------
    name : str
        The controller's name (used in results, tables and block names).
    law : numba dispatcher
        The compiled law (decorate it with :func:`erectctl.njit`); see the
        module docstring for its signature.
    parameters : dict or array_like
        Named parameters ``{name: value}`` (packed into ``cp`` in this order),
        or a float vector with ``parameter_names``.
    measurements : tuple of str
        The measured signals the law reads, in the order it reads them from
        ``meas``; names from :data:`MEASUREMENT_NAMES`.  ``theta_dot`` is the
        rate sensor where one is fitted, else (sampled runs) the encoder's
        filtered difference.
    states : tuple of str
        Names of the controller states (empty for a static law).
    outputs : tuple of str
        Output names; the first two must be ``"u1"``, ``"u2"`` [V].
    x0 : array_like, optional
        Initial controller state (default zeros).
    parameter_names : tuple of str, optional
        Names of the entries of a vector ``parameters``.
    state_scales : array_like, optional
        Typical magnitude of each state [its unit] (finite-difference steps
        and scaling of linear models; default 1).
    linear_states : tuple of str, optional
        The states kept in linear models (default all).  Impact-speed
        memories, which do not act at a hold, are dropped by the paper's
        controllers.
    hold_state : callable, optional
        ``hold_state(op, evaluate, meas0, weights=None) -> xc0``: the
        controller state at the hold ``op`` of
        :func:`erectctl.analysis.operating_point`, where ``evaluate(xc)``
        gives (u, dxc) with the reference held and ``meas0`` are the declared
        measurements at the hold (``weights``: a network's, else None).
        Default: least squares of (u - op.u, dxc) over the states; the linear
        analysis (:func:`erectctl.analysis.linearize`, ``margins_table``,
        ``erectctl linearize``) refuses a controller with no such state and
        says so.
    info : dict, optional
        Anything else the controller's author wants to keep with it (the
        paper's controllers keep their ``kind``, ``gains`` and ``nominal``).

    Raises
    ------
    ParameterError
        For a law that is not a numba dispatcher, an unknown measurement, bad
        or duplicate names, outputs that do not start with u1, u2, or
        non-finite parameters.
    """

    name: str
    law: Callable[..., None]
    parameters: Mapping[str, float] | ArrayLike = field(default_factory=dict)
    measurements: tuple[str, ...] = ("theta", "theta_dot")
    states: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ("u1", "u2")
    x0: ArrayLike | None = None
    # parameter_names and linear_states: None is replaced in __post_init__ (the
    # parameters' names, all states), so they are tuples once constructed
    parameter_names: tuple[str, ...] = None  # type: ignore[assignment]
    state_scales: ArrayLike | None = None
    linear_states: tuple[str, ...] = None  # type: ignore[assignment]
    hold_state: Callable[..., ArrayLike] | None = field(default=None, repr=False)
    info: dict[str, object] = field(default_factory=dict, repr=False)

    def __post_init__(self):
        owner = _check_name(self.name)
        _check_law(owner, self.law)
        cp, names = _check_parameters(owner, self.parameters, self.parameter_names)
        self._set(parameters=cp, parameter_names=names)
        self._set(measurements=_check_measurements(owner, self.measurements))
        self._set(states=_check_states(owner, self.states))
        self._set(outputs=_check_outputs(owner, self.outputs))
        self._set(x0=_check_x0(owner, self.x0, self.states))
        self._set(state_scales=_check_scales(owner, self.state_scales, self.states))
        self._set(linear_states=_check_linear_states(owner, self.linear_states, self.states))
        _check_hold_state(owner, self.hold_state)
        check_output_names(self)
        check_law_bounds(self)

    def _set(self, **values):
        """Store checked values on the frozen instance."""
        for name, value in values.items():
            object.__setattr__(self, name, value)

    # -- numbers -----------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of controller states."""
        return len(self.states)

    @property
    def n_outputs(self) -> int:
        """Number of outputs (u1, u2 and the diagnostics)."""
        return len(self.outputs)

    def parameter(self, name: str) -> float:
        """The value of the parameter ``name``."""
        try:
            return float(np.asarray(self.parameters)[self.parameter_names.index(name)])
        except ValueError:
            raise ParameterError(f"controller {self.name!r} has no parameter {name!r}; it "
                                 f"has {', '.join(self.parameter_names)}") from None

    def replace(self, **parameters: float) -> "Controller":
        """A copy with some named parameters changed.

        Examples
        --------
        >>> ctrl2 = ctrl.replace(kp=60.0)                     # doctest: +SKIP
        """
        unknown = sorted(set(parameters) - set(self.parameter_names))
        if unknown:
            raise ParameterError(f"controller {self.name!r} has no parameter(s) {unknown}; "
                                 f"it has {', '.join(self.parameter_names)}")
        cp = np.array(self.parameters)
        for k, v in parameters.items():
            cp[self.parameter_names.index(k)] = v
        from dataclasses import replace
        return replace(self, parameters=cp)

    def evaluate(self, t: float, xc: ArrayLike, ref: ArrayLike,
                 meas: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Call the law once: the outputs ``y`` and the state derivative ``dxc``.

        Parameters
        ----------
        t : float
            Time [s].
        xc : array_like
            Controller state.
        ref : array_like, shape (4,)
            Reference [x1d, dx1d, ddx1d, dddx1d].
        meas : array_like
            The declared measurements, in order.

        Returns
        -------
        y, dxc : ndarray
        """
        y = np.empty(self.n_outputs)
        dxc = np.empty(self.n_states)
        # writable C-contiguous copies: the law is compiled for float64[::1] only
        self.law(float(t), np.array(xc, dtype=float), np.array(ref, dtype=float),
                 np.array(meas, dtype=float), np.array(self.parameters), y, dxc)
        return y, dxc

    @property
    def measurement_index(self) -> np.ndarray:
        """Positions of the declared measurements in :data:`MEASUREMENT_NAMES`."""
        return np.array([MEASUREMENT_NAMES.index(m) for m in self.measurements],
                        dtype=np.int64)


# -- checks of a controller against the loop it runs in -----------------------------

#: Signal names a controller output may not take: the plant's outputs and states, the
#: reference, the measurements, the disturbance ``d`` and the run's derived
#: ``tracking_error`` (:mod:`erectctl.simulation.results`).  The engines keep every
#: signal of a run under one name, so a controller output of one of these names would
#: replace the plant's signal (compiled engine) or duplicate a label (python-control).
_RESERVED_KINDS = (("plant output", OUTPUT_NAMES), ("plant state", STATE_NAMES),
                   ("reference signal", REFERENCE_NAMES), ("measurement", MEASUREMENT_NAMES),
                   ("loop input", tuple(n for n in INPUT_NAMES if n not in ("u1", "u2"))),
                   ("derived run signal", ("tracking_error",)))
RESERVED_NAMES = tuple(dict.fromkeys(n for _kind, names in _RESERVED_KINDS for n in names))


def check_output_names(ctrl):
    """Refuse controller outputs (u1, u2 aside) named like a signal of the loop.

    Parameters
    ----------
    ctrl : Controller
        The controller (its :attr:`~Controller.outputs` are checked against
        :data:`RESERVED_NAMES`).

    Raises
    ------
    ParameterError
        Naming each clashing output and what it clashes with.
    """
    clashes = []
    for name in ctrl.outputs[2:]:
        what = [kind for kind, names in _RESERVED_KINDS if name in names]
        if what:
            clashes.append(f"{name!r} ({' and '.join(what)})")
    if clashes:
        raise ParameterError(f"controller {ctrl.name!r}: output name(s) {', '.join(clashes)} "
                             f"clash with signals of the loop; give the diagnostic another "
                             f"name (e.g. with a prefix)")


#: Entries the probe call of :func:`check_law_bounds` puts after each vector it passes.
PROBE_TAIL = 256
# the probe point: t [s]; reference [rad, rad/s, rad/s^2, rad/s^3]; measurements in the
# order of MEASUREMENT_NAMES [rad, rad/s, Pa, Pa, Pa, Pa, m, m], near a 30 deg hold in motion
_PROBE_T = 1.0
_PROBE_REF = (0.53, 0.05, 0.01, 0.001)
_PROBE_MEAS = dict(zip(MEASUREMENT_NAMES, (0.52, 0.045, 2.6e6, 1.0e6, 3.0e6, 1.0e6,
                                           1.34, 1.338)))
# tail fills compared with the finite baseline 0: NaN propagates through products with
# zero, the two numbers flip comparisons and min/max either way
_PROBE_FILLS = (float("nan"), 0.5, -1.0e6)


def _probe(ctrl, tails, out_fill):
    """Call the law once on exact-length views of longer buffers; (y, dxc) buffers, whole.

    ``tails`` maps "states", "reference", "measurements", "parameters" to the
    fill of that buffer's tail (default 0); ``y`` and ``dxc`` are prefilled
    with ``out_fill`` over their whole length.
    """
    vectors = {"states": ctrl.x0, "reference": _PROBE_REF,
               "measurements": [_PROBE_MEAS[m] for m in ctrl.measurements],
               "parameters": ctrl.parameters}
    views = []
    for what, values in vectors.items():
        n = len(values)
        buf = np.full(n + PROBE_TAIL, tails.get(what, 0.0))
        buf[:n] = values
        views.append(buf[:n])
    y = np.full(ctrl.n_outputs + PROBE_TAIL, out_fill)
    dxc = np.full(ctrl.n_states + PROBE_TAIL, out_fill)
    try:
        ctrl.law(_PROBE_T, *views, y[:ctrl.n_outputs], dxc[:ctrl.n_states])
    except Exception as exc:  # noqa: BLE001 -- the law's own error (or numba's typing error)
        raise ParameterError(f"controller {ctrl.name!r}: the law failed when called at "
                             f"t = {_PROBE_T} s near a 30 deg hold: "
                             f"{type(exc).__name__}: {exc}") from None
    return y, dxc


#: The law's argument holding each vector.
_ARGUMENT = {"states": "xc", "reference": "ref", "measurements": "meas", "parameters": "cp"}


def _same(a, b):
    return np.array_equal(a, b, equal_nan=True)


def _unwritten(ctrl, y0, dxc0):
    """Names of the outputs and state rates the law leaves as ``y0``, ``dxc0`` had them
    (NaN): those that change when the buffers start at 0 instead."""
    y1, dxc1 = _probe(ctrl, {}, 0.0)
    return ([ctrl.outputs[i] for i in range(ctrl.n_outputs) if not _same(y0[i], y1[i])]
            + [f"d{ctrl.states[i]}/dt" for i in range(ctrl.n_states)
               if not _same(dxc0[i], dxc1[i])])


def check_law_bounds(ctrl):
    """Refuse a law that reads or writes beyond the vectors its controller declares.

    The law is called (compiled, as every engine calls it) at one plausible
    point of an erection (t = 1 s, near a 30 deg hold, the controller's
    ``x0`` and parameters) with each input vector (states, reference,
    measurements, parameters) an exact-length view of a longer buffer, as in
    the engines, where the vector is followed by other data.  numba does not
    check bounds, so a read past the end gets the tail of the buffer: the
    outputs are compared between a tail of zeros and tails of NaN, 0.5 and
    -1e6.  Any change means the law reads past the end of that vector.  The
    tails of ``y`` and ``dxc`` are checked to be untouched (no write past
    the end), and the declared entries to be written (same result with
    ``y``, ``dxc`` prefilled with NaN and with 0).

    Limits: one point of the state space, so a read only on a branch not
    taken there (e.g. only once the load has landed) is not seen; reads more
    than :data:`PROBE_TAIL` entries past the end are not seen (they read
    other memory in the probe as in the run); a read whose value has no
    effect on the outputs at the point (a dead read) is not reported.  Cost:
    ten calls of the compiled law (microseconds); the first controller of a
    law in a process loads the law's compiled code from the disk cache (on
    a warm cache about 10-30 ms for the paper's RISE law; compiled once on a
    cold cache), the same code the python-control engine and
    :meth:`Controller.evaluate` use.

    Parameters
    ----------
    ctrl : Controller
        The controller.

    Raises
    ------
    ParameterError
        Naming the vector read past its end (with its declared length), the
        outputs or state rates written past the end or not written, or the
        law's own error at the probe point.
    """
    owner = f"controller {ctrl.name!r}"
    y0, dxc0 = _probe(ctrl, {}, float("nan"))
    sizes = {"states": ctrl.n_states, "reference": len(REFERENCE_NAMES),
             "measurements": len(ctrl.measurements), "parameters": ctrl.parameters.size}
    for what, n in sizes.items():
        for fill in _PROBE_FILLS:
            y, dxc = _probe(ctrl, {what: fill}, float("nan"))
            if not (_same(y, y0) and _same(dxc, dxc0)):
                raise ParameterError(
                    f"{owner}: the law reads past the end of {_ARGUMENT[what]} (its "
                    f"{what}: {n} declared); a law may read only the entries its "
                    f"controller declares")
    n_out, n_st = ctrl.n_outputs, ctrl.n_states
    if not (np.all(np.isnan(y0[n_out:])) and np.all(np.isnan(dxc0[n_st:]))):
        raise ParameterError(f"{owner}: the law writes past the end of y (it declares "
                             f"{n_out} outputs) or of dxc ({n_st} states)")
    unwritten = _unwritten(ctrl, y0, dxc0)
    if unwritten:
        raise ParameterError(f"{owner}: the law does not write {', '.join(unwritten)}; it "
                             f"must write every entry of y and dxc at every call")
