"""Bounds on the arguments of the runs, and the checks of the parameter objects.

:func:`erectctl.simulate` and :func:`erectctl.simulation.simulate_open_loop`
refuse, before any work, a horizon beyond :data:`T_FINAL_MAX`, a sampling
interval outside [:data:`DT_MIN`, :data:`DT_MAX`] or a grid of more than
:data:`N_SAMPLES_MAX` samples (the series of a run are held in memory:
1e6 samples of the ~70 recorded signals are about 0.6 GB), and parameter
objects of the wrong type.

Layer: simulation.  Imports the base and model layers only.
"""

from .._validate import check_duration, check_int, check_real, check_step
from ..errors import ParameterError
from ..model.parameters import check_parameters

__all__ = ["T_FINAL_MAX", "DT_MIN", "DT_MAX", "N_SAMPLES_MAX", "RTOL_MIN", "RTOL_MAX",
           "U_LIMIT", "check_parameters", "check_grid", "check_rtol", "check_samples"]

#: Longest horizon of a run [s] (the erection cases last 23-32 s, plus settling).
T_FINAL_MAX = 600.0
#: Smallest and largest sampling interval of the recorded series [s].
DT_MIN = 1e-5
DT_MAX = 1.0
#: Most samples a run records.
N_SAMPLES_MAX = 1_000_000
#: Relative tolerances the integrators accept.
RTOL_MIN = 1e-12
RTOL_MAX = 1e-2
#: Largest |pump command| of an open-loop run [V] (the pumps saturate at
#: pump.u_max, 10 V by default; beyond this a command means nothing).
U_LIMIT = 1e3


def check_grid(t_final, dt):
    """(t_final, dt) of a uniform output grid, checked: t_final in (0, T_FINAL_MAX] [s],
    dt in [DT_MIN, DT_MAX] [s], at most N_SAMPLES_MAX samples."""
    t_final = check_duration("t_final", t_final, T_FINAL_MAX)
    dt = check_step("dt", dt, DT_MIN, DT_MAX)
    n = int(t_final / dt) + 1
    if n > N_SAMPLES_MAX:
        raise ParameterError(f"t_final / dt = {t_final:g} s / {dt:g} s gives {n} samples; "
                             f"at most {N_SAMPLES_MAX} (raise dt or shorten t_final)")
    return t_final, dt


def check_rtol(rtol):
    """``rtol`` in [RTOL_MIN, RTOL_MAX]."""
    return check_real("rtol", rtol, lo=RTOL_MIN, hi=RTOL_MAX)


def check_samples(name, n):
    """``n`` as a number of samples in [2, N_SAMPLES_MAX]."""
    return check_int(name, n, 2, N_SAMPLES_MAX)
