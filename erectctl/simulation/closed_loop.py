"""Closed-loop runs of the paper's comparison (Section 4): :func:`simulate`.

Two engines run the same equations: ``"compiled"`` integrates the fused
closed loop of :mod:`erectctl.simulation.fused` with SUNDIALS CVODE
(:mod:`erectctl.simulation.cvode`); ``"control"`` integrates
:func:`erectctl.closed_loop` with :func:`control.input_output_response` and
the solver of :func:`solver_options`.  :func:`reference_solution` is the run
at tight tolerances both are judged against
(:func:`erectctl.simulation.reference.deviation`).

Layer: simulation.  Imports the model, controllers and blocks layers.
"""

import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    import control
else:
    from .._lazy import control
from ..blocks import closed_loop, closed_loop_initial_state
from ..controllers.gainfile import GainSet
from ..controllers.gains import Gains, PIDGains, check_controller
from ..controllers.nn import RBFNetwork
from ..controllers.paper import paper_controller
from ..controllers.protocol import Controller
from ..controllers.nominal import resolve_models
from ..controllers.trajectory import Trajectory, TrajectorySpec, build_trajectory
from .._validate import check_bool, check_choice, check_duration, check_int, check_real, \
    check_step, check_str
from ..errors import ParameterError
from ..model.dynamics import OUTPUT_NAMES, STATE_NAMES
from ..model.equilibrium import rest_state
from ..model.parameters import Parameters
from ..model.sensors import Sensors
from . import fused
from .laws import LoopFunctions, loop_functions
from .cvode import STATUS_MESSAGES, integrate, rhs_cfunc
from .limits import (DT_MAX, DT_MIN, T_FINAL_MAX,
                     check_grid, check_parameters, check_rtol)
from .reference import REFERENCE_ATOL_FACTOR, REFERENCE_RTOL
from .results import RESULT_SIGNALS, SimulationResult, make_result
from .sampled import check_sampling, run_sampled
from .tolerances import atol_for, loop_atol, plant_atol

__all__ = ["simulate", "ENGINES", "DT_OUT", "SETTLE", "SCIPY_METHODS", "closed_loop_problem",
           "ClosedLoopProblem", "resolve_controller", "solver_options", "CONTROL_METHOD",
           "CONTROL_RTOL", "COMPILED_RTOL", "reference_solution"]

#: Default sampling interval of the recorded series [s].
DT_OUT = 5e-3
#: Time after the end of the reference that a run goes on for [s].
SETTLE = 2.0
ENGINES = ("compiled", "control")
#: Methods of :func:`scipy.integrate.solve_ivp` the control engine accepts.
SCIPY_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
#: Integrators of the compiled engine (SUNDIALS CVODE, BDF with dense LU).
COMPILED_SOLVERS = ("cvode",)
#: The hand-written methods the compiled engine had before CVODE replaced them.
RETIRED_SOLVERS = ("bdf", "dopri5", "rodas4")
#: Default relative tolerance of the compiled engine [-].
COMPILED_RTOL = 1e-6
#: Default :func:`scipy.integrate.solve_ivp` method of the control engine and of
#: :func:`solver_options`: Radau IIA, order 5, L-stable (chosen by
#: benchmarks/bench_solvers.py; see :func:`solver_options`).
CONTROL_METHOD = "Radau"
#: Default relative tolerance of the control engine and of :func:`solver_options` [-].
CONTROL_RTOL = 1e-6


def _check_case(case):
    return check_int("case", case, 1, 2)


def _check_arguments(controller, case, engine, params, nominal, gains, t_final, rtol, dt,
                     disturbance, solver):
    """Every argument of :func:`simulate`, checked before any work (ParameterError)."""
    if not isinstance(controller, Controller):
        check_controller(controller)
    case = _check_case(case)
    engine = check_choice("engine", engine, ENGINES)
    check_parameters("params", params)
    check_parameters("nominal", nominal)
    if t_final is not None:
        t_final = check_duration("t_final", t_final, T_FINAL_MAX)
    dt = check_step("dt", dt, DT_MIN, DT_MAX)
    if t_final is not None:
        check_grid(t_final, dt)
    disturbance = check_bool("disturbance", disturbance)
    check_str("solver", solver, allow_none=True)
    if rtol is None:
        rtol = COMPILED_RTOL if engine == "compiled" else CONTROL_RTOL
    rtol = check_rtol(rtol)
    if engine == "compiled":
        solver = "cvode" if solver is None else solver
        if solver in RETIRED_SOLVERS:
            raise ParameterError(f"solver = {solver!r} was retired: the compiled engine "
                                 f"integrates with SUNDIALS CVODE (solver='cvode', the "
                                 f"default); scipy's methods go with engine='control'")
        if solver not in COMPILED_SOLVERS:
            raise ParameterError(f"solver = {solver!r} is not a method of the compiled engine "
                                 f"({', '.join(COMPILED_SOLVERS)}); scipy's methods go with "
                                 f"engine='control'")
    else:
        solver = CONTROL_METHOD if solver is None else solver
        if solver not in SCIPY_METHODS:
            raise ParameterError(f"solver = {solver!r} is not a method of the control engine "
                                 f"({', '.join(SCIPY_METHODS)})")
    return case, engine, t_final, rtol, dt, disturbance, solver


def _grid(traj, t_final, dt):
    """The output grid: [0, t_final] every dt (default horizon: the reference plus SETTLE)."""
    t_final, dt = check_grid(traj.duration + SETTLE if t_final is None else t_final, dt)
    return np.arange(0.0, t_final + 0.5 * dt, dt)


def resolve_controller(controller, params=None, nominal=None, *, gains=None, centres=None,
                       traj=None):
    """The :class:`~erectctl.controllers.protocol.Controller` a run uses.

    A name of :data:`erectctl.CONTROLLER_NAMES` builds the paper's
    controller with ``gains``, ``centres`` and the nominal model ``nominal``
    (default: :func:`erectctl.nominal_parameters` of ``params``), and with
    the planned reference ``traj`` for the derived pre-build time of a
    stage-change compensation; a :class:`Controller` is used as it is (it
    carries its own parameters, so ``gains`` and ``centres`` must be None).

    Raises
    ------
    ParameterError
        For an unknown name, gains of the wrong kind, or gains given with a
        :class:`Controller`.
    """
    if isinstance(controller, Controller):
        if gains is not None or centres is not None:
            raise ParameterError(f"controller {controller.name!r} carries its own parameters; "
                                 f"gains and centres apply to the paper's controllers given "
                                 f"by name")
        return controller
    check_controller(controller)
    params, nominal = resolve_models(params, nominal)
    return paper_controller(controller, gains, nominal, centres=centres, traj=traj)


def _loop_setup(controller, case, params, nominal, gains, centres):
    case = _check_case(case)
    params, nominal = resolve_models(params, nominal)
    # the planner is part of the controller: it knows the nominal model only
    traj = build_trajectory(TrajectorySpec.for_case(case, nominal))
    ctrl = resolve_controller(controller, params, nominal, gains=gains, centres=centres,
                              traj=traj)
    return params, nominal, traj, ctrl


@dataclass(frozen=True)
class ClosedLoopProblem:
    """The fused closed loop of one run, ready for a compiled integrator.

    Attributes
    ----------
    x0 : ndarray
        Initial state: :func:`erectctl.rest_state`, then the controller's ``x0``.
    p : ndarray
        Vector of :func:`erectctl.simulation.fused.pack_closed_loop`.
    names : list of str
        State names (plant, then controller).
    traj : erectctl.controllers.trajectory.Trajectory
    controller : Controller
    functions : erectctl.simulation.laws.LoopFunctions
        The compiled right-hand side, series and sampled loop of the
        controller's law (from the law registry).
    params, nominal : Parameters
    """

    x0: np.ndarray
    p: np.ndarray
    names: list[str]
    traj: Trajectory
    controller: Controller
    functions: LoopFunctions
    params: Parameters
    nominal: Parameters

    @property
    def cp(self) -> np.ndarray:
        """The controller's parameter vector."""
        return np.asarray(self.controller.parameters)

    @property
    def rhs(self) -> Callable[[float, np.ndarray], np.ndarray]:
        """``rhs(t, x) -> dx`` of this problem (calls the compiled right-hand side)."""
        fn, p = self.functions.rhs, self.p
        return lambda t, x: fn(t, x, p)


def closed_loop_problem(controller: str | Controller, case: int = 1, *,
                        params: Parameters | None = None, nominal: Parameters | None = None,
                        gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                        centres: RBFNetwork | ArrayLike | None = None,
                        disturbance: bool = True) -> ClosedLoopProblem:
    """Set up the fused closed loop of ``controller`` on ``case`` (see :func:`simulate`)."""
    params, nominal, traj, ctrl = _loop_setup(controller, case, params, nominal, gains,
                                              centres)
    x_plant = rest_state(params)
    names = list(STATE_NAMES) + list(ctrl.states)
    x0 = np.concatenate([x_plant, ctrl.x0])
    p = fused.pack_closed_loop(params.packed(), ctrl, knots=traj.knots, coeffs=traj.coeffs,
                               theta0=x_plant[0], theta_end=traj.spec.theta_end,
                               disturbance=disturbance)
    return ClosedLoopProblem(x0=x0, p=p, names=names, traj=traj, controller=ctrl,
                             functions=loop_functions(ctrl), params=params,
                             nominal=nominal)


def _signals(series, ctrl, t):
    """The named series of a run: views of the (contiguous) columns of ``closed_loop_series``."""
    cols = list(OUTPUT_NAMES) + list(fused.signal_names(ctrl))
    signals = {name: series[:, i] for i, name in enumerate(cols)}
    zeros = np.zeros_like(t)
    for name in RESULT_SIGNALS:
        if name != "tracking_error" and name not in signals:
            signals[name] = zeros.copy()
    return signals


def _simulate_compiled(controller, case, params, nominal, gains, centres, t_final, rtol, dt,
                       disturbance, solver, atol_factor=1.0):
    prob = closed_loop_problem(controller, case, params=params, nominal=nominal, gains=gains,
                               centres=centres, disturbance=disturbance)
    x0, p, names, traj, ctrl = prob.x0, prob.p, prob.names, prob.traj, prob.controller
    t = _grid(traj, t_final, dt)
    rhs_cfunc(prob.functions.rhs)        # compile (or load) before the clock starts
    start = time.perf_counter()
    res = integrate(prob.functions.rhs, x0, p, t, rtol=rtol,
                    atol=atol_factor * loop_atol(ctrl))
    wall = time.perf_counter() - start
    X, failure = res.x, None
    if not res.success:
        # keep the samples the integrator reached; the result says where it stopped
        reached = np.all(np.isfinite(X), axis=1)
        n = max(1, int(np.argmin(reached)) if not reached.all() else len(t))
        t, X = t[:n], X[:n]
        failure = (float(t[-1]), f"{res.message} ({solver}, {ctrl.name}, case {case})")
    series = prob.functions.series(t, X, p)
    return make_result(kind=ctrl.name, case=case, engine="compiled", t=t,
                       signals=_signals(series, ctrl, t), wall=wall, n_rhs=res.n_rhs,
                       t_end=traj.duration, states=X, state_names=names, params=prob.params,
                       theta_end=traj.spec.theta_end, failure=failure)


def _simulate_sampled(controller, case, params, nominal, gains, centres, t_final, rtol, dt,
                      disturbance, sample_time, delay, sensors):
    prob = closed_loop_problem(controller, case, params=params, nominal=nominal, gains=gains,
                               centres=centres, disturbance=disturbance)
    ctrl, traj = prob.controller, prob.traj
    t = _grid(traj, t_final, dt)
    start = time.perf_counter()
    run = run_sampled(prob, t, sample_time_s=sample_time, delay=delay, sensors=sensors,
                      rtol=rtol, atol_plant=plant_atol())
    wall = time.perf_counter() - start
    t, failure = run.t, None
    if run.flag < 0:
        failure = (float(t[-1]) if t.size else 0.0,
                   f"{STATUS_MESSAGES.get(run.flag, f'CVODE flag {run.flag}')} (cvode, "
                   f"sampled every {sample_time:g} s, {ctrl.name}, case {case})")
    series = fused.held_series(t, np.ascontiguousarray(run.X), prob.p)
    cols = list(OUTPUT_NAMES) + list(fused.signal_names(ctrl)[:fused.N_REFERENCE]) + ["d"]
    signals = {name: series[:, i].copy() for i, name in enumerate(cols)}
    for i, name in enumerate(ctrl.outputs):
        signals[name] = run.Y[:, i].copy()
    signals["u1"], signals["u2"] = run.U[:, 0].copy(), run.U[:, 1].copy()   # what acts
    for name in RESULT_SIGNALS:
        if name != "tracking_error" and name not in signals:
            signals[name] = np.zeros_like(t)
    states = np.hstack([run.X, run.XC])
    return make_result(kind=ctrl.name, case=case, engine="compiled", t=t, signals=signals,
                       wall=wall, n_rhs=run.stats["n_rhs"], t_end=traj.duration,
                       states=states, state_names=prob.names, params=prob.params,
                       theta_end=traj.spec.theta_end, failure=failure)


def solver_options(sys: "control.InputOutputSystem", controller: Controller | None = None, *,
                   method: str | None = None, rtol: float | None = None) -> dict[str, Any]:
    """The solver arguments of :func:`control.input_output_response` for an erectctl system.

    Pass them on: ``control.input_output_response(sys, T, U, x0,
    **solver_options(sys, ctrl))``.  Without them python-control integrates
    with scipy's default RK45, an explicit method whose step the stiff
    pressure and contact modes limit, with one absolute tolerance for states
    eleven decades apart.

    The default is scipy's Radau (implicit Runge-Kutta, order 5, L-stable)
    at rtol 1e-6 with the per-state absolute tolerances of the compiled
    engine.  Judged against :func:`reference_solution` on whole runs
    (``python benchmarks/bench_solvers.py``, the README's solver table), it
    is the most accurate of LSODA, BDF and Radau at rtol 1e-6 and 1e-8 on
    every run measured, and the only one that follows the oscillating
    synchronisation error of a user's sliding-mode controller with a sync
    term (examples/sliding_mode_sync.py) sample by sample.  LSODA (when it
    switches to BDF) and BDF use variable-order BDF, which is not A-stable
    above order 2 and distorts lightly damped oscillations: the likely
    reason they do worse there.  Its wall time is of the order of LSODA's
    (the table gives both).  tests/test_engines.py checks that these
    defaults keep tracking and sync M_e within 2 % of the reference's.

    Parameters
    ----------
    sys : control.InputOutputSystem
        :func:`erectctl.closed_loop` or :func:`erectctl.plant` (states
        labelled ``plant_<name>``/``ctrl_<name>`` or by their bare names).
    controller : str or Controller, optional
        The loop's controller (its states' absolute tolerances); needed when
        ``sys`` has controller states.  A name builds the paper's
        controller with its default gains.
    method : str, optional
        A :func:`scipy.integrate.solve_ivp` method (:data:`SCIPY_METHODS`);
        default :data:`CONTROL_METHOD`.
    rtol : float, optional
        Relative tolerance [-], default :data:`CONTROL_RTOL`.

    Returns
    -------
    dict
        ``solve_ivp_method`` and ``solve_ivp_kwargs`` (``rtol`` and the
        per-state ``atol`` of :mod:`erectctl.simulation.tolerances`).

    Raises
    ------
    ParameterError
        For an unknown method, an ``rtol`` out of bounds, or a system with
        controller states and no ``controller``.
    """
    method = CONTROL_METHOD if method is None else method
    check_str("method", method)
    if method not in SCIPY_METHODS:
        raise ParameterError(f"method = {method!r} is not a solve_ivp method "
                             f"({', '.join(SCIPY_METHODS)})")
    rtol = check_rtol(CONTROL_RTOL if rtol is None else rtol)
    labels = list(sys.state_labels)
    has_ctrl = any(name.startswith("ctrl_") for name in labels)
    if controller is None:
        if has_ctrl:
            raise ParameterError(f"system {sys.name!r} has controller states; pass its "
                                 f"controller (a name or a Controller) for their tolerances")
        atol = atol_for(labels)
    else:
        atol = atol_for(labels, resolve_controller(controller))
    return {"solve_ivp_method": method, "solve_ivp_kwargs": {"rtol": rtol, "atol": atol}}


class _RhsRecord:
    """What the solver asked of a system's right-hand side: the count, the last time and
    the first time it was non-finite [s] (None while it stayed finite)."""

    def __init__(self):
        self.calls = 0
        self.last_t = 0.0
        self.first_nonfinite = None


def _count_rhs_calls(sys):
    """Record the right-hand-side evaluations of ``sys`` (:class:`_RhsRecord`).

    :func:`control.input_output_response` reports no evaluation count, and
    python-control offers no hook for one.  This wraps the system's
    ``_rhs``, python-control's (private) function of ``(t, x, u)`` that
    scipy's solver calls, on this freshly built instance only (no other
    system is touched); besides the count it keeps the time of the last call
    and of the first non-finite derivative, which say where a solver that
    raises stopped.  A non-finite signal inside the loop (a law's command)
    makes python-control's interconnection report an "algebraic loop"; that
    is raised as the ValueError of a run that left the model's domain.  It is
    the one use of a python-control internal in the package; a python-control
    without ``_rhs`` raises AttributeError here.
    """
    record = _RhsRecord()
    base_rhs = sys._rhs

    def counted_rhs(tt, x, u):
        record.calls += 1
        record.last_t = float(tt)
        try:
            dx = base_rhs(tt, x, u)
        except RuntimeError as err:
            # the closed loop has no algebraic loop (no block feeds its input straight
            # through to an output that comes back to it): python-control reports one when
            # a non-finite signal never equals itself in its fixed-point iteration
            if "algebraic loop" not in str(err):
                raise
            if record.first_nonfinite is None:
                record.first_nonfinite = float(tt)
            raise ValueError(f"a signal of the loop was non-finite at t = {float(tt):.6g} s "
                             f"(python-control: {err})") from err
        if record.first_nonfinite is None and not np.all(np.isfinite(dx)):
            record.first_nonfinite = float(tt)
        return dx

    sys._rhs = counted_rhs
    return record


#: What scipy's solvers raise when the run has left the model's domain (a
#: finite-difference Jacobian of non-finite derivatives cannot be factored).
_SOLVER_ERRORS = (ValueError, ArithmeticError, np.linalg.LinAlgError)


class _JacobianOverflow:
    """Context in which scipy's finite-difference Jacobian (num_jac) overflow warnings are
    noted (``seen``) for the failure message, and every other warning is passed on."""

    def __init__(self):
        self.seen = False
        self._context = warnings.catch_warnings(record=True)
        self._caught = []

    def __enter__(self):
        self._caught = self._context.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc):
        self._context.__exit__(*exc)
        for w in self._caught:
            if (issubclass(w.category, RuntimeWarning) and "overflow" in str(w.message)
                    and "scipy" in w.filename and "_ivp" in w.filename):
                self.seen = True
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return False


def _control_response(sys, t, x0, options, record, what):
    """:func:`control.input_output_response` of ``sys`` on ``t``; (response, failure).

    A solver that reports failure gives (its partial response, (time, message)).
    A solver that *raises* (scipy's Radau on a diverging run: "array must not
    contain infs or NaNs" from the LU of its Jacobian) is run again on the
    samples before the time of its last evaluation, and the failure names the
    run, that time, the error and, if the derivatives had turned non-finite,
    when; if even that shorter run raises, a RuntimeError says the same.
    """
    guard = _JacobianOverflow()
    try:
        with guard:
            resp = control.input_output_response(sys, t, 0, x0, ignore_errors=True, **options)
    except _SOLVER_ERRORS as err:
        when = record.last_t
        cause = f"{options['solve_ivp_method']} raised {type(err).__name__}: {err}"
        if guard.seen:
            cause += "; scipy's finite-difference Jacobian (num_jac) had overflowed"
        if record.first_nonfinite is not None:
            cause += (f"; the derivatives were non-finite from t = "
                      f"{record.first_nonfinite:.6g} s on (the run left the model's domain)")
        message = f"{cause} ({what})"
        keep = t[t < when]
        if keep.size < 2:
            raise RuntimeError(f"the control engine stopped at t = {when:.6g} s: "
                               f"{message}") from err
        try:
            with _JacobianOverflow():
                resp = control.input_output_response(sys, keep, 0, x0, ignore_errors=True,
                                                     **options)
        except _SOLVER_ERRORS as again:
            raise RuntimeError(f"the control engine stopped at t = {when:.6g} s: {message}; "
                               f"the run to {keep[-1]:.6g} s raised again") from again
        return resp, (when, message)
    if resp.success:
        return resp, None
    reached = np.asarray(resp.time, dtype=float)
    note = "; scipy's finite-difference Jacobian (num_jac) had overflowed" if guard.seen else ""
    return resp, (float(reached[-1]) if reached.size else 0.0,
                  f"{resp.message}{note} ({what})")


def _simulate_control(controller, case, params, nominal, gains, centres, t_final, rtol, dt,
                      disturbance, solver):
    params, nominal, traj, ctrl = _loop_setup(controller, case, params, nominal, gains,
                                              centres)
    sys = closed_loop(ctrl, case, params=params, nominal=nominal, disturbance_on=disturbance)
    x0 = closed_loop_initial_state(sys, params, ctrl)
    t = _grid(traj, t_final, dt)
    record = _count_rhs_calls(sys)
    start = time.perf_counter()
    resp, failure = _control_response(sys, t, x0, solver_options(sys, ctrl, method=solver,
                                                                  rtol=rtol),
                                      record, f"{solver}, {ctrl.name}, case {case}")
    wall = time.perf_counter() - start
    if failure is not None:
        t = np.asarray(resp.time, dtype=float)
    signals = {name: np.asarray(resp.outputs[i], dtype=float)
               for i, name in enumerate(resp.output_labels)}
    for name in RESULT_SIGNALS:
        if name != "tracking_error" and name not in signals:
            signals[name] = np.zeros_like(t)
    return make_result(kind=ctrl.name, case=case, engine="control", t=t, signals=signals,
                       wall=wall, n_rhs=record.calls, t_end=traj.duration,
                       states=np.asarray(resp.states).T, state_names=resp.state_labels,
                       params=params, theta_end=traj.spec.theta_end, failure=failure)


def simulate(controller: str | Controller, case: int = 1, *, engine: str = "compiled",
             params: Parameters | None = None, nominal: Parameters | None = None,
             gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
             centres: RBFNetwork | ArrayLike | None = None, t_final: float | None = None,
             rtol: float | None = None, dt: float = DT_OUT, disturbance: bool = True,
             solver: str | None = None, sample_time: float | None = None, delay: float = 0.0,
             sensors: Sensors | None = None) -> SimulationResult:
    """Simulate one controller on one erection case of Section 4.

    Parameters
    ----------
    controller : {"RISE-NN-TAS", "RISE-TAS", "RFC-TAS", "PID-CC"} or Controller
        One of the paper's controllers by name, or any
        :class:`~erectctl.controllers.protocol.Controller`.
    case : {1, 2}
        Slow (1) or fast (2) erection.
    engine : {"compiled", "control"}
        ``"compiled"``: the fused closed loop (:mod:`erectctl.simulation.fused`)
        integrated by SUNDIALS CVODE (:mod:`erectctl.simulation.cvode`);
        ``"control"``: :func:`control.input_output_response` on
        :func:`erectctl.closed_loop` with a scipy solver
        (:func:`solver_options`).  Both use the same equation functions and
        per-state ``atol``; both are judged against
        :func:`reference_solution` by tests/test_engines.py.
    params : Parameters, optional
        True plant.
    nominal : Parameters, optional
        The controllers' model (default: the stated errors of
        :mod:`erectctl.controllers.nominal`).
    gains : Gains or PIDGains, optional
        Gains of a paper controller given by name.
    centres : array_like, optional
        RBF centres (RISE-NN-TAS by name).
    t_final : float, optional
        Horizon [s], in (0, :data:`T_FINAL_MAX`]; default: end of the
        reference plus :data:`SETTLE`.
    rtol : float, optional
        Relative tolerance, in [:data:`RTOL_MIN`, :data:`RTOL_MAX`]; default
        :data:`COMPILED_RTOL` on the compiled engine and :data:`CONTROL_RTOL`
        on the control engine.
    dt : float
        Sampling interval of the series and of the metrics [s], in
        [:data:`DT_MIN`, :data:`DT_MAX`], at most :data:`N_SAMPLES_MAX` samples.
    disturbance : bool
        Include d(t) = 5e4 sin t N m.
    solver : str, optional
        Integration method.  Compiled engine: ``"cvode"`` (default and only:
        SUNDIALS CVODE, variable-order BDF with dense LU and its
        difference-quotient Jacobian; the retired ``"bdf"``, ``"dopri5"`` and
        ``"rodas4"`` raise :class:`~erectctl.ParameterError`); control engine: a
        :func:`scipy.integrate.solve_ivp` method, default
        :data:`CONTROL_METHOD` (``"Radau"``, chosen against
        :func:`reference_solution`, see :func:`solver_options`, which gives
        a block-path user the same arguments for
        :func:`control.input_output_response`).
    sample_time : float, optional
        T [s]: run the controller as a digital one, sampling its measurements
        and updating its commands every T with a zero-order hold, the plant
        continuous in between (:mod:`erectctl.simulation.sampled`; compiled
        engine).  None (default): the continuous-time loop.
    delay : float
        Computation delay tau [s], 0 <= tau <= T: the command computed at
        t_k acts from t_k + tau.
    sensors : Sensors, optional
        The sensors of a sampled controller (bias, noise, quantization, and
        whether a rate sensor is fitted); default: ideal sensors with a rate
        sensor.  Only with ``sample_time``.

    Returns
    -------
    SimulationResult
        With ``diagnostics`` (and ``ok``): an integrator that stops early
        does not raise; the result then holds the samples it reached and a
        fatal ``integration_failed`` warning.

    Raises
    ------
    ParameterError
        Before any work, for an unknown controller, case, engine or solver,
        ``params`` or ``nominal`` that are not :class:`erectctl.Parameters`
        (a dict or a file name: build one with ``Parameters.from_dict`` or
        ``Parameters.from_toml``), gains of the wrong kind, ``t_final``
        outside (0, :data:`T_FINAL_MAX`] s, ``dt`` outside [:data:`DT_MIN`,
        :data:`DT_MAX`] s, more than :data:`N_SAMPLES_MAX` samples, ``rtol``
        outside [:data:`RTOL_MIN`, :data:`RTOL_MAX`] or a ``disturbance``
        that is not a bool.  The message names the argument and the bound.
    """
    case, engine, t_final, rtol, dt, disturbance, solver = _check_arguments(
        controller, case, engine, params, nominal, gains, t_final, rtol, dt, disturbance,
        solver)
    sample_time, delay, sensors = check_sampling(sample_time, delay, sensors, engine=engine)
    if sample_time is not None:
        return _simulate_sampled(controller, case, params, nominal, gains, centres, t_final,
                                 rtol, dt, disturbance, sample_time, delay, sensors)
    run = _simulate_compiled if engine == "compiled" else _simulate_control
    return run(controller, case, params, nominal, gains, centres, t_final, rtol, dt,
               disturbance, solver)


def reference_solution(controller: str | Controller, case: int = 1, *,
                       params: Parameters | None = None, nominal: Parameters | None = None,
                       gains: Gains | PIDGains | GainSet | Mapping[str, object] | None = None,
                       centres: RBFNetwork | ArrayLike | None = None,
                       t_final: float | None = None, dt: float = DT_OUT,
                       disturbance: bool = True, rtol: float = REFERENCE_RTOL,
                       atol_factor: float = REFERENCE_ATOL_FACTOR) -> SimulationResult:
    """The run of :func:`erectctl.simulate` at the tolerances of the reference.

    The compiled engine (SUNDIALS CVODE) on the fused closed loop at
    ``rtol`` = :data:`~erectctl.simulation.reference.REFERENCE_RTOL` (1e-10)
    and the per-state absolute tolerances times
    :data:`~erectctl.simulation.reference.REFERENCE_ATOL_FACTOR` (1e-2); the
    arguments are those of :func:`erectctl.simulate`.  Tightening both by a further factor of 10
    moves no tracking or sync M_e of the eight paper runs and of the
    examples' user controllers by more than 0.1 % of itself
    (``python benchmarks/bench_solvers.py --runs all --converge``;
    tests/test_engines.py checks one run).

    Parameters
    ----------
    rtol : float
        Relative tolerance [-], in [:data:`RTOL_MIN`, :data:`RTOL_MAX`].
    atol_factor : float
        Factor on the per-state absolute tolerances [-], in (0, 1].
    controller, case, params, nominal, gains, centres, t_final, dt, disturbance
        As :func:`erectctl.simulate`.

    Returns
    -------
    SimulationResult
        ``engine`` is ``"compiled"``.

    Raises
    ------
    ParameterError
        As :func:`erectctl.simulate`.
    """
    case, _, t_final, rtol, dt, disturbance, solver = _check_arguments(
        controller, case, "compiled", params, nominal, gains, t_final, rtol, dt,
        disturbance, None)
    atol_factor = check_real("atol_factor", atol_factor, lo=0.0, hi=1.0, lo_open=True)
    return _simulate_compiled(controller, case, params, nominal, gains, centres, t_final, rtol,
                              dt, disturbance, solver, atol_factor=atol_factor)
