"""Simulations: the fused closed loop, the CVODE integrator, open- and closed-loop runs.

Modules
-------
fused
    The closed loop fused into one compiled right-hand side (law-generic).
sampled
    The sampled-data loop: a digital controller, the plant held in between.
laws
    The law registry: each law's compiled functions for every engine
    (``register_law``, ``loop_functions``).
userlaws
    The generated, disk-cached loop module of a user's law (compiled once
    per machine).
cvode
    SUNDIALS CVODE driving numba right-hand sides (generic: knows no loop).
cvcall
    CVODE called by address from numba: callbacks and the ``cv_*``
    primitives of sampled-data loops.
sundials
    Finding, loading and checking the SUNDIALS libraries; CVODE's flags.
tolerances
    Absolute tolerances and Jacobian scales of every state.
results
    :class:`SimulationResult` and the metrics of Eqs. 69-71.
diagnostics
    Events and warnings of a run (lift-off, relief valve, saturation,
    cavitation margin, failed erection).
limits
    Bounds on the arguments of the runs and their checks.
open_loop
    :func:`simulate_open_loop`: the plant under constant pump commands.
closed_loop
    :func:`simulate`: the paper's comparison runs, on either engine;
    :func:`reference_solution` (the same run at tight tolerances) and
    :func:`solver_options` (the solver of the control engine, for
    :func:`control.input_output_response`).
reference
    :func:`deviation`: a run judged against its reference solution.

Layer: simulation.  May import the model, controllers and blocks layers,
never analysis, reports or the command line.
"""

from .closed_loop import (CONTROL_METHOD, CONTROL_RTOL, DT_OUT, ENGINES, SETTLE,
                          ClosedLoopProblem, closed_loop_problem, reference_solution, simulate,
                          solver_options)
from .reference import Deviation, ErrorDeviation, deviation
from .open_loop import EVENT_MARGIN, OpenLoopEvents, OpenLoopResult, simulate_open_loop
from .diagnostics import RunEvent, RunWarning
from .limits import DT_MAX, DT_MIN, N_SAMPLES_MAX, T_FINAL_MAX
from .results import RESULT_SIGNALS, Metrics, SimulationResult
from .tolerances import plant_atol

__all__ = ["simulate_open_loop", "OpenLoopResult", "OpenLoopEvents", "plant_atol",
           "EVENT_MARGIN", "simulate", "SimulationResult", "Metrics", "RESULT_SIGNALS",
           "ENGINES", "DT_OUT", "SETTLE", "closed_loop_problem", "ClosedLoopProblem",
           "RunEvent", "RunWarning", "T_FINAL_MAX", "DT_MIN", "DT_MAX", "N_SAMPLES_MAX",
           "reference_solution", "solver_options", "CONTROL_METHOD", "CONTROL_RTOL",
           "deviation", "Deviation", "ErrorDeviation"]
