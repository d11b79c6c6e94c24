"""Linear analysis around erection holds and the stability conditions of the paper.

Modules
-------
operating
    Holds: :func:`operating_point` finds the static hold of the plant at an
    erection angle with :func:`control.find_operating_point`
    (:class:`OperatingPoint`).
linear
    Linear models: :func:`linearize` gives the plant alone, or a
    controller's loop opened at the plant input, as a named
    :class:`control.StateSpace`, with scaled central-difference Jacobians.
frequency
    Frequency domain: :func:`margins` (loop-at-a-time, common/differential
    mode, disk margins), :func:`margins_table`, :func:`bode_data` and
    :func:`bode_by_angle`; :func:`plot_margins` draws a table.
discretize
    Discretisation of any continuous linear system or loop: the exact
    zero-order-hold and delay discretisation (:func:`sample_with_delay`),
    the encoder's rate estimate (:func:`rate_estimate`), a plant and a
    controller wired into the discrete loop (:func:`discretize_loop`).
discrete
    The sampled-data loop of a digital controller (sample time T, delay
    tau): the plant and the controller linearized separately
    (:func:`linearize_parts`), the discrete loop (:func:`sampled_loop`),
    its margins on the unit circle
    (:func:`discrete_margins`, :func:`discrete_margins_table`,
    :func:`loop_margins`), the sample time where it loses stability
    (:func:`stability_limit`) and the sensor noise on the commands
    (:func:`measurement_noise`).
lyapunov
    The matrix Lambda of Eq. 60 (:func:`lyapunov_matrix`,
    :class:`LambdaCheck`, :func:`feasibility_map`, :func:`plot_feasibility`).
describing
    Limit cycles predicted by describing functions (Coulomb friction, pump
    saturation) and measured in runs (:func:`limit_cycles`,
    :func:`oscillation`).
network
    The RBF network along the references: :func:`diagnose` (feature
    singular values, equivalent integral gain), :func:`gain_matched_gains`,
    :func:`designed_network` (the Section 3.3 K-means design).
energy
    The power audit of a run (:func:`power_balance`, :class:`PowerBalance`):
    the power of every element, passivity and the energy balance.
nonsmooth
    How a linear model treats the Coulomb frictions and the RISE sign term
    (:data:`TREATMENTS`: in motion along the reference, at rest, excluded;
    :class:`NonSmooth`).
frest
    The loop transfer function measured on the nonlinear closed loop
    (:func:`estimate_frequency_response`, :class:`FrequencyResponseEstimate`).
uncertainty
    The lumped uncertainty (:func:`acceleration_residual`) and the RISE gain
    condition of Eq. 53 estimated from a closed-loop simulation
    (:func:`rise_bound_check`, :class:`RiseBoundCheck`).

Angles: :func:`operating_point`, :func:`linearize` and :func:`margins` take
the erection angle in radians (like every state of the package);
:func:`margins_table`, :func:`plot_margins`, :func:`bode_by_angle` and the
command line take lists of angles in degrees, because they are report
facing.

Layer: analysis.  May import the model, controllers, blocks, figures and
simulation layers, never reports or the command line.

Examples
--------
>>> import numpy as np
>>> from erectctl import analysis
>>> op = analysis.operating_point(np.radians(30.0))
>>> bool(op.residual < 1e-9)
True
>>> analysis.lyapunov_matrix(k1=10, k2=10, k3=30, k4=30, kr=20).positive_definite
True
"""

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    # what the lazy __getattr__ below returns, for type checkers (never run)
    from ..figures import plot_margins
    from .describing import (LimitCycle, describing_locus, limit_cycle_table, limit_cycles,
                             loop_mode, oscillation)
    from .discrete import (LoopParts, discrete_margins, discrete_margins_table, linearize_parts,
                           loop_margins, measurement_noise, sampled_loop, stability_limit)
    from .discretize import discretize_loop, rate_estimate, sample_with_delay
    from .linear import linearize
    from .lyapunov import (LAMBDA_GAINS, PAPER_LAMBDA_GAINS, LambdaCheck, feasibility_map,
                           lyapunov_matrix, plot_feasibility)
    from .frequency import LOOPS, BodeData, bode_by_angle, bode_data, margins, margins_table
    from .operating import DEFAULT_ANGLES_DEG, REDUCED_STATE_NAMES, OperatingPoint, operating_point
    from .frest import FrequencyResponseEstimate, estimate_frequency_response
    from .nonsmooth import NonSmooth, TREATMENTS
    from .energy import PowerBalance, plot_power_balance, power_balance
    from .network import designed_network, diagnose, gain_matched_gains
    from .uncertainty import (RiseBoundCheck, acceleration_residual, bound_estimates,
                              rise_bound_check)

#: Where each name of :data:`__all__` is defined (module of this package, or
#: ``..figures``).  A module is imported the first time one of its names is
#: looked up (PEP 562): a campaign's worker needs :mod:`.lyapunov` only, not
#: the linear and frequency analysis and the python-control they load.
_WHERE = {
    "..figures": ("plot_margins",),
    ".describing": ("LimitCycle", "describing_locus", "limit_cycle_table", "limit_cycles",
                    "loop_mode", "oscillation"),
    ".discrete": ("LoopParts", "discrete_margins", "discrete_margins_table", "linearize_parts",
                  "loop_margins", "measurement_noise", "sampled_loop", "stability_limit"),
    ".discretize": ("discretize_loop", "rate_estimate", "sample_with_delay"),
    ".linear": ("linearize",),
    ".lyapunov": ("LAMBDA_GAINS", "PAPER_LAMBDA_GAINS", "LambdaCheck", "feasibility_map",
                  "lyapunov_matrix", "plot_feasibility"),
    ".frequency": ("LOOPS", "BodeData", "bode_by_angle", "bode_data", "margins",
                   "margins_table"),
    ".operating": ("DEFAULT_ANGLES_DEG", "REDUCED_STATE_NAMES", "OperatingPoint",
                   "operating_point"),
    ".frest": ("FrequencyResponseEstimate", "estimate_frequency_response"),
    ".nonsmooth": ("NonSmooth", "TREATMENTS"),
    ".energy": ("PowerBalance", "plot_power_balance", "power_balance"),
    ".network": ("designed_network", "diagnose", "gain_matched_gains"),
    ".uncertainty": ("RiseBoundCheck", "acceleration_residual", "bound_estimates",
                     "rise_bound_check"),
}
_MODULE_OF = {name: module for module, names in _WHERE.items() for name in names}

__all__ = [
    "OperatingPoint", "operating_point", "linearize", "margins", "margins_table",
    "plot_margins", "bode_data", "BodeData", "bode_by_angle", "LambdaCheck",
    "lyapunov_matrix", "feasibility_map", "plot_feasibility", "RiseBoundCheck",
    "rise_bound_check", "bound_estimates", "acceleration_residual", "REDUCED_STATE_NAMES",
    "LOOPS", "LAMBDA_GAINS", "PAPER_LAMBDA_GAINS", "DEFAULT_ANGLES_DEG", "LimitCycle",
    "limit_cycles", "limit_cycle_table", "describing_locus", "loop_mode",
    "oscillation", "PowerBalance",
    "power_balance", "plot_power_balance",
    "diagnose", "gain_matched_gains", "designed_network", "LoopParts", "linearize_parts",
    "sample_with_delay", "rate_estimate", "discretize_loop", "sampled_loop", "loop_margins",
    "discrete_margins", "discrete_margins_table", "stability_limit", "measurement_noise",
    "FrequencyResponseEstimate", "estimate_frequency_response", "NonSmooth", "TREATMENTS",
]


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value          # looked up once; monkeypatch and setattr see it
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
