"""The plant's equations: parameters, kinematics, contacts, hydraulics, dynamics.

Modules
-------
parameters
    :class:`Parameters` and its typed, bounded groups (TOML in and out).
packing
    Layout of the packed parameter vector the equation functions read.
smoothing
    Named smooth approximations of non-smooth terms, each with a width.
kinematics
    The four-bar linkage (Eqs. 1-2).
collision
    Inter-stage Hertz contacts (Eqs. 4-6).
hydraulics
    Pump-controlled hydraulics of one cylinder (Eqs. 12-18).
dynamics
    Equations of motion of the whole plant (24 states).
equilibrium
    The rest state and static balances.

Every equation is one plain numba function of scalars and small arrays:
no python-control, no integration, no plotting.

Layer: model, the bottom.  Imports only the package's base modules
(:mod:`erectctl.errors`, :mod:`erectctl._jit`), numpy and scipy.
"""

from .dynamics import INPUT_NAMES, N_OUTPUTS, N_STATES, OUTPUT_NAMES, STATE_NAMES
from .equilibrium import rest_state, static_balance
from .parameters import (Collision, Cylinder, Disturbance, Fluid, Load, Mechanism, Parameters,
                         Pump, Twist, describe)

__all__ = ["Parameters", "Mechanism", "Load", "Cylinder", "Pump", "Fluid", "Collision",
           "Twist", "Disturbance", "describe", "STATE_NAMES", "OUTPUT_NAMES", "INPUT_NAMES",
           "N_STATES", "N_OUTPUTS", "rest_state", "static_balance"]
