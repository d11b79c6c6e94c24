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
from dataclasses import dataclass, field

import numba
import numpy as np
from numba import types
from numba.core.registry import CPUDispatcher

from ..errors import ParameterError
from ..model.dynamics import STATE_NAMES
from ..model.sensors import MEASUREMENT_NAMES

__all__ = ["Controller", "LAW_TYPE", "REFERENCE_NAMES", "MEASUREMENT_NAMES", "law_signature",
           "is_law"]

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
    clash = sorted(set(outputs) & set(REFERENCE_NAMES + MEASUREMENT_NAMES))
    if clash:
        raise ParameterError(f"{owner}: output names {clash} clash with input names")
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
        ``hold_state(op, evaluate) -> xc0``: the controller state at the
        hold ``op`` of :func:`erectctl.analysis.operating_point`, where
        ``evaluate(xc)`` gives (u, dxc) with the reference held.  Default:
        least squares of (u - op.u, dxc) over the states.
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
    law: object
    parameters: object = field(default_factory=dict)
    measurements: tuple = ("theta", "theta_dot")
    states: tuple = ()
    outputs: tuple = ("u1", "u2")
    x0: object = None
    parameter_names: tuple = None
    state_scales: object = None
    linear_states: tuple = None
    hold_state: object = field(default=None, repr=False)
    info: dict = field(default_factory=dict, repr=False)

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

    def _set(self, **values):
        """Store checked values on the frozen instance."""
        for name, value in values.items():
            object.__setattr__(self, name, value)

    # -- numbers -----------------------------------------------------------
    @property
    def n_states(self):
        """Number of controller states."""
        return len(self.states)

    @property
    def n_outputs(self):
        """Number of outputs (u1, u2 and the diagnostics)."""
        return len(self.outputs)

    def parameter(self, name):
        """The value of the parameter ``name``."""
        try:
            return float(self.parameters[self.parameter_names.index(name)])
        except ValueError:
            raise ParameterError(f"controller {self.name!r} has no parameter {name!r}; it "
                                 f"has {', '.join(self.parameter_names)}") from None

    def replace(self, **parameters):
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

    def evaluate(self, t, xc, ref, meas):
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
    def measurement_index(self):
        """Positions of the declared measurements in :data:`MEASUREMENT_NAMES`."""
        return np.array([MEASUREMENT_NAMES.index(m) for m in self.measurements],
                        dtype=np.int64)
