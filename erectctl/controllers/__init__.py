"""The controllers of the paper: reference, nominal model and control laws.

Every law is a plain numba function of (controller state, reference,
measurements, parameter vector) that the python-control blocks of
:mod:`erectctl.blocks` and the fused simulator of
:mod:`erectctl.simulation.fused` both call.

Modules
-------
trajectory
    The reference erection trajectory x1d(t) (constant power, C^3).
nominal
    The controllers' nominal model: its parameters and its equations.
nn
    The RBF network of RISE-NN-TAS (Eqs. 29-33): input scaling, features,
    the paper's hidden layer.
network_design
    The network against the gains: the feature diagnostic, matched RISE
    gains, the designed hidden layer (K-means, Section 3.3).
compensation
    The collision compensation (stage change, in position) and its switch.
rise
    Backstepping with RISE (and the network): RISE-NN-TAS, RISE-TAS, RFC-TAS.
allocation
    Thrust allocation (Eq. 37).
flow
    Flows and pump commands (Eqs. 46-49).
pid
    PID with cross-coupling (PID-CC).
gains
    Gains and the packed parameter vectors the laws read.
reference
    Controller references: a paper name, ``FILE.py:OBJ`` or
    ``package.module:OBJ`` to a controller (``load_controller``).

Layer: controllers.  May import :mod:`erectctl.model` and the package's
base modules, nothing above.
"""

from .allocation import allocation_law
from .flow import flow_law
from .compensation import CollisionCompensation
from .gains import (ANTI_WINDUP_MODES, C_AW_MODE, C_AW_WIDTH, C_BETA, C_CENTRES, C_COLL_LAMBDA,
                    C_COLL_MODE, C_COLL_TP, C_EPS_SIGN,
                    C_EPS_STAGE, C_GAMMA, C_K1, C_K2, C_K3, C_K4, C_KR, C_KS, C_NN_N,
                    C_NN_OFFSET, C_NN_SCALE, C_NN_WIDTH, C_NOMINAL, CONTROLLER_NAMES,
                    N_CONTROLLER_PARAMS, N_PID_PARAMS, P_KC, P_KD, P_KI, P_KP, P_NOMINAL, Gains,
                    PIDGains, check_controller, controller_vector, paper_controller_vector,
                    pid_vector)
from .nominal import (nominal_acceleration, nominal_areas, nominal_end_stop_force,
                      nominal_inertia, nominal_parameters, nominal_retracted_stop_force,
                      nominal_stop_force, nominal_stop_force_rate, nominal_thrust,
                      reference_thrust)
from .pid import pid_cc_law
from .rise import anti_windup_factor, rise_law, rise_state_size

__all__ = [
    "C_K1", "C_K2", "C_K3", "C_K4", "C_KR", "C_KS", "C_BETA", "C_GAMMA", "C_EPS_SIGN",
    "C_EPS_STAGE", "C_NN_WIDTH", "C_NN_N", "C_NN_OFFSET", "C_NN_SCALE", "C_COLL_MODE",
    "C_COLL_LAMBDA", "C_COLL_TP", "C_AW_MODE", "C_AW_WIDTH", "C_CENTRES", "C_NOMINAL",
    "N_CONTROLLER_PARAMS", "ANTI_WINDUP_MODES", "anti_windup_factor", "CollisionCompensation",
    "P_KP", "P_KI", "P_KD", "P_KC", "P_NOMINAL", "N_PID_PARAMS",
    "nominal_parameters", "nominal_areas", "nominal_thrust", "nominal_inertia",
    "nominal_stop_force", "nominal_end_stop_force", "nominal_retracted_stop_force",
    "nominal_stop_force_rate", "nominal_acceleration", "reference_thrust", "rise_law",
    "allocation_law", "flow_law", "pid_cc_law", "rise_state_size", "CONTROLLER_NAMES",
    "Gains", "PIDGains", "controller_vector", "pid_vector", "check_controller",
    "paper_controller_vector",
]
