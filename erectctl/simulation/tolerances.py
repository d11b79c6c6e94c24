"""Integration tolerances of the plant and controller states, and Jacobian scales.

The states span eleven decades (pressures ~1e6 Pa, twist angles ~1e-4 rad,
contact penetrations ~1e-4 m), so each kind of state has its own absolute
tolerance (:func:`plant_atol`, :func:`atol_for`) and its own typical
magnitude for finite-difference Jacobian increments (:func:`typ_for`).

Layer: simulation.  Imports the model layer only.
"""

from collections.abc import Sequence

import numpy as np

from ..model.dynamics import STATE_NAMES

__all__ = ["plant_atol", "controller_atol", "loop_atol", "atol_for", "typ_for", "OPEN_LOOP_RTOL"]

#: Absolute tolerance of each kind of plant state, keyed by its name without
#: the cylinder index (see :func:`plant_atol`).
_ATOL = {
    "theta": 1e-9,          # [rad]
    "theta_dot": 1e-8,      # [rad/s]
    "omega1": 1e-9,         # [rad]
    "omega1_dot": 3e-11,    # [rad/s]
    "omega2": 1e-9,         # [rad]
    "omega2_dot": 3e-11,    # [rad/s]
    "s": 1e-9,              # [m]
    "s_dot": 1e-8,          # [m/s]
    "P_Z": 0.1,             # [Pa]
    "P_F": 0.1,             # [Pa]
    "v0_base": 1e-8,        # [m/s]
    "v0_stage": 1e-8,       # [m/s]
    "v0_seat": 1e-8,        # [m/s]
    "v0_end": 1e-8,         # [m/s]
    "P_c": 0.1,             # [Pa]
}

#: Relative tolerance of the open-loop runs [-].
OPEN_LOOP_RTOL = 1e-7


def plant_atol(state_names: Sequence[str] = STATE_NAMES) -> np.ndarray:
    """Absolute integration tolerance of each plant state.

    The states span eleven decades (pressures ~1e6 Pa, twist angles ~1e-4 rad,
    contact penetrations ~1e-4 m), so one scalar ``atol`` is either too loose
    for the small states or wastes steps on the large ones.  The values are
    chosen so that the absolute error is negligible against what each state
    does in the model:

    * pressures ``P_Z``, ``P_F``, ``P_c``: 0.1 [Pa].  They never fall below the
      anti-cavitation pressure (1e5 Pa), where ``rtol = 1e-7`` alone already
      gives 0.01 Pa; 0.1 Pa on the largest area (2.7e-2 m^2) is a force error
      of 3 mN against thrusts of 1e5 N.
    * positions ``s`` and angles ``theta``, ``omega1``, ``omega2``: 1e-9 [m]
      or [rad], well below the Hertz penetrations (1e-5..1e-3 m) and the
      twist (1e-5..1e-3 rad) that must be resolved.
    * rates ``s_dot``, ``theta_dot``: 1e-8 [m/s] or [rad/s], about 1e-7 of
      their rms in an erection (0.06..0.12).
    * twist rates ``omega1_dot``, ``omega2_dot``: 3e-11 [rad/s], 1e-7 of the
      smallest rms of a paper run (3.4e-4 rad/s, RISE-TAS case 1; 5e-3 for a
      sliding-mode controller).  They are 20..300 times smaller than the other
      rates, and the twist they carry sets the phase of the synchronisation
      error at the stage change, where its peak M_e is taken: at 1e-8, as for
      the other rates, the compiled engine at rtol 1e-6 read a sliding-mode
      controller's sync M_e 27 % and its tracking M_e 2.8 % off the
      reference; at 1e-10 1.6 % and 0.0 %, at 3e-11 0.8 % and 0.0 %, at
      1e-11 0.3 % (examples/sliding_mode_sync.py, case 1).  The paper's eight
      runs take 13 % more right-hand-side evaluations than at 1e-8 and their
      M_e move by at most 0.06 %, except the sync M_e of RISE-NN-TAS case 2
      (the run that diverges): 0.7 %, to half its former distance from the
      reference.
    * impact-speed memories ``v0_*``: 1e-8 [m/s]; they are floored at
      ``collision.v0_min`` (0.1 m/s) where they act, so this is 1e-7
      relative, like ``rtol``.

    Parameters
    ----------
    state_names : sequence of str
        Names of the states, as in :data:`erectctl.STATE_NAMES`; a trailing
        cylinder index (``P_Z1``) is ignored.

    Returns
    -------
    ndarray
        One tolerance per state, in the units of the state.

    Raises
    ------
    ValueError
        If a state name has no tolerance.
    """
    atol = np.empty(len(state_names))
    for i, name in enumerate(state_names):
        key = name if name in _ATOL else name.rstrip("0123456789")
        if key not in _ATOL:
            raise ValueError(f"no absolute tolerance for state {name!r}; "
                             f"known: {', '.join(_ATOL)}")
        atol[i] = _ATOL[key]
    return atol



#: Absolute tolerances of the controller states [their units].
_CTRL_ATOL = {"rise_integral": 1e-8, "v0_end": 1e-8, "v0_base": 1e-8, "int_e1": 1e-9,
              "int_e2": 1e-9}
_W_ATOL = 1e-8
#: Typical magnitudes for the Jacobian increments of the compiled engine.
_TYP = {"theta": 1.0, "theta_dot": 0.1, "omega1": 1e-3, "omega1_dot": 1e-2,
        "omega2": 1e-3, "omega2_dot": 1e-2, "s": 1.0, "s_dot": 0.1, "P_Z": 1e7,
        "P_F": 1e7, "P_c": 1e7, "v0_base": 0.1, "v0_stage": 0.1, "v0_seat": 0.1, "v0_end": 0.1,
        "rise_integral": 1.0, "int_e1": 0.1, "int_e2": 0.1}

def controller_atol(controller):
    """Absolute tolerance of each state of ``controller`` [its unit].

    The paper's controller states have the values of the table above; any
    other state gets 1e-8 times its typical magnitude
    (:attr:`~erectctl.controllers.protocol.Controller.state_scales`), as the
    paper's have.
    """
    out = np.empty(controller.n_states)
    for i, (name, scale) in enumerate(zip(controller.states, controller.state_scales)):
        if name in _CTRL_ATOL:
            out[i] = _CTRL_ATOL[name]
        elif name.startswith("W") and name[1:].isdigit():
            out[i] = _W_ATOL
        else:
            out[i] = 1e-8 * scale
    return out


def loop_atol(controller):
    """Absolute tolerances of the fused closed-loop state [plant | controller]."""
    return np.concatenate([plant_atol(), controller_atol(controller)])


def atol_for(state_names, controller=None):
    """Absolute tolerances for python-control's state labels of a closed loop or a plant.

    ``plant_<name>`` states (and bare plant names) get :func:`plant_atol`,
    ``ctrl_<name>`` states :func:`controller_atol` of ``controller`` (None:
    a system without controller states).
    """
    catol = {} if controller is None else dict(zip(controller.states,
                                                   controller_atol(controller)))
    out = np.empty(len(state_names))
    for i, name in enumerate(state_names):
        if name.startswith("ctrl_") and name[len("ctrl_"):] in catol:
            out[i] = catol[name[len("ctrl_"):]]
        else:
            out[i] = plant_atol([name[len("plant_"):] if name.startswith("plant_")
                                 else name])[0]
    return out


def typ_for(state_names):
    """Typical magnitude of each state for the Jacobian increments of the compiled BDF."""
    out = np.empty(len(state_names))
    for i, name in enumerate(state_names):
        bare = name.rstrip("0123456789") if name not in _TYP else name
        out[i] = _TYP.get(bare, 1.0)
    return out
