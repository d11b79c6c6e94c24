"""erectctl: dual-cylinder synchronous control of a multi-link erection mechanism.

A toolbox built on python-control for the system of Zhu et al., "Neural
Network-Based Dual-Cylinder Synchronous Control of a Multi-Link Erection
Mechanism", Electronics 11(16) 2542, 2022.

The package is layered; each layer imports only those below it
(``docs/architecture.md``):

========================  ===================================================
``erectctl.model``        the plant's equations and parameters
``erectctl.controllers``  reference, nominal model and control laws
``erectctl.blocks``       python-control blocks (``erectctl.figures``: drawing)
``erectctl.simulation``   fused loop, CVODE integrator, open- and closed-loop runs
``erectctl.analysis``     holds, linearization, margins, Lambda and beta checks
``erectctl.reports``      paper comparison, frequency-domain and campaign reports
``erectctl.campaign``     robustness campaigns (Monte Carlo, faults) on many workers
``erectctl.cli``          the ``erectctl`` command line
========================  ===================================================

This module re-exports the public API (each name is imported on first use).
"""

import importlib

from ._version import __version__
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    # what the lazy __getattr__ below returns, for type checkers (never run)
    from .errors import ParameterError, OperatingPointError
    from ._jit import njit
    from .model.sensors import MEASUREMENT_NAMES, Sensor, Sensors, encoder, realistic_sensors
    from .controllers.protocol import Controller
    from .controllers.paper import paper_controller
    from .model.parameters import (Parameters, Mechanism, Load, Cylinder, Pump, Fluid, Collision,
                                   Twist, Disturbance, Faults)
    from .model.dynamics import STATE_NAMES, OUTPUT_NAMES, INPUT_NAMES
    from .model.equilibrium import rest_state
    from .controllers.gains import CONTROLLER_NAMES, Gains, PIDGains
    from .controllers.gainfile import GainSet
    from .controllers.adaptive_allocation import AllocationAdaptation
    from .controllers.nominal import nominal_parameters
    from .controllers.trajectory import reference
    from .blocks import (plant, disturbance, trajectory, controller, backstepping, allocation, flow,
                         closed_loop, closed_loop_initial_state)
    from .simulation import simulate, SimulationResult, Metrics
    from .analysis import (OperatingPoint, operating_point, linearize, margins, margins_table,
                           lyapunov_matrix, feasibility_map, rise_bound_check)

#: Where each public name lives: {module: names}.  The names are imported on
#: first use (PEP 562), so that ``import erectctl.model`` loads the model
#: layer only and ``erectctl --help`` does not import the numerics.
_EXPORTS = {
    "erectctl.errors": ("ParameterError", "OperatingPointError"),
    "erectctl._jit": ("njit",),
    "erectctl.model.sensors": ("MEASUREMENT_NAMES", "Sensor", "Sensors", "encoder",
                               "realistic_sensors"),
    "erectctl.controllers.protocol": ("Controller",),
    "erectctl.controllers.paper": ("paper_controller",),
    "erectctl.model.parameters": ("Parameters", "Mechanism", "Load", "Cylinder", "Pump", "Fluid",
                                  "Collision", "Twist", "Disturbance", "Faults"),
    "erectctl.model.dynamics": ("STATE_NAMES", "OUTPUT_NAMES", "INPUT_NAMES"),
    "erectctl.model.equilibrium": ("rest_state",),
    "erectctl.controllers.gains": ("CONTROLLER_NAMES", "Gains", "PIDGains"),
    "erectctl.controllers.gainfile": ("GainSet",),
    "erectctl.controllers.adaptive_allocation": ("AllocationAdaptation",),
    "erectctl.controllers.nominal": ("nominal_parameters",),
    "erectctl.controllers.trajectory": ("reference",),
    "erectctl.blocks": ("plant", "disturbance", "trajectory", "controller", "backstepping",
                        "allocation", "flow", "closed_loop", "closed_loop_initial_state"),
    "erectctl.simulation": ("simulate", "SimulationResult", "Metrics"),
    "erectctl.analysis": ("OperatingPoint", "operating_point", "linearize", "margins",
                          "margins_table", "lyapunov_matrix", "feasibility_map",
                          "rise_bound_check"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
#: The subpackages and modules reachable as attributes (``erectctl.analysis``).
_SUBMODULES = ("model", "controllers", "blocks", "figures", "simulation", "analysis", "reports",
               "campaign", "tune", "cli", "errors")

__all__ = [
    "__version__", "Parameters", "Mechanism", "Load", "Cylinder", "Pump", "Fluid", "Collision",
    "Twist", "Disturbance", "Faults", "ParameterError", "OperatingPointError", "plant",
    "disturbance",
    "rest_state", "STATE_NAMES", "OUTPUT_NAMES", "INPUT_NAMES", "controller", "allocation",
    "flow", "closed_loop", "closed_loop_initial_state", "CONTROLLER_NAMES", "Gains",
    "PIDGains", "nominal_parameters", "simulate", "SimulationResult", "Metrics", "trajectory",
    "reference", "OperatingPoint", "operating_point", "linearize", "margins", "margins_table",
    "lyapunov_matrix", "feasibility_map", "rise_bound_check", "njit", "MEASUREMENT_NAMES",
    "Sensor", "Sensors", "encoder", "Controller", "paper_controller", "backstepping",
    "GainSet", "AllocationAdaptation", "realistic_sensors",
]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | set(_SUBMODULES))
