"""The RBF network along the erection references: diagnostic, gain matching, design.

The drivers of :mod:`erectctl.controllers.network_design` that need the planned
references or closed-loop runs:

* :func:`reference_samples`: the references of the cases as the controllers
  plan them (nominal model), sampled like a run;
* :func:`diagnose`: singular values of a network's feature matrix along
  them and its equivalent integral gain
  (:class:`~erectctl.controllers.network_design.NetworkDiagnostic`);
* :func:`gain_matched_gains`: RISE-TAS gains whose integral action matches
  a network's mean equivalent gain;
* :func:`uncertainty_samples` and :func:`designed_network`: the paper's
  Section 3.3 design, K-means on the scaled input along the references,
  with the lumped uncertainty of RISE-TAS runs as the function to learn.

Layer: analysis.  Imports the model, controllers and simulation layers.
"""

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..controllers.gainfile import coerce_gains
from ..controllers.gains import Gains
from ..controllers.network_design import (NetworkDesign, NetworkDiagnostic, design_network,
                                          matched_rise_gains, network_diagnostic)
from ..controllers.nn import RBFNetwork, paper_network
from ..controllers.nominal import resolve_models
from ..controllers.trajectory import TrajectorySpec, build_trajectory
from ..simulation.closed_loop import DT_OUT, SETTLE, simulate
from ..errors import ParameterError
from ..model.parameters import Parameters
from .uncertainty import residual_series

__all__ = ["reference_inputs", "reference_samples", "diagnose", "gain_matched_gains",
           "uncertainty_samples", "designed_network", "network_choice", "CENTRES_CHOICES",
           "CASES"]

#: The erection cases whose references a network is diagnosed and designed on.
CASES = (1, 2)


def reference_inputs(case, params=None, nominal=None, *, dt=DT_OUT, settle=SETTLE):
    """Sample times and the reference [x1d, dx1d, ddx1d, dddx1d] of a case.

    Planned from the nominal model, as :func:`erectctl.simulate` does, and
    sampled every ``dt`` [s] over the run's horizon (the reference plus
    ``settle`` [s] at rest).  The reference of a run starts at the rest
    angle, a few micro-radians below zero; these samples start at zero.

    Returns
    -------
    t : ndarray (N,)
    ref : ndarray (4, N)
    """
    params, nominal = resolve_models(params, nominal)
    traj = build_trajectory(TrajectorySpec.for_case(case, nominal))
    t = np.arange(0.0, traj.duration + settle + 0.5 * dt, dt)
    return t, traj(t)


def reference_samples(cases=CASES, params=None, nominal=None):
    """The references of ``cases`` (:func:`reference_inputs`) side by side, (4, N)."""
    return np.concatenate([reference_inputs(c, params, nominal)[1] for c in cases], axis=1)


def diagnose(network: RBFNetwork | None = None, cases: Sequence[int] = CASES, *,
             gains: Gains | None = None, params: Parameters | None = None,
             nominal: Parameters | None = None) -> NetworkDiagnostic:
    """Feature diagnostic of ``network`` along the references of ``cases``.

    Parameters
    ----------
    network : RBFNetwork, optional
        Default :func:`erectctl.controllers.nn.paper_network`.
    gains : Gains, optional
        Its width, Gamma and the RISE gains (default :class:`Gains`).

    Returns
    -------
    NetworkDiagnostic
    """
    network = paper_network() if network is None else network
    return network_diagnostic(network, reference_samples(cases, params, nominal), gains)


def gain_matched_gains(network: RBFNetwork | None = None, gains: Gains | None = None, *,
                       cases: Sequence[int] = CASES, params: Parameters | None = None,
                       nominal: Parameters | None = None, which: str = "mean") -> Gains:
    """RISE-TAS gains with k2 raised so that its integral matches ``network``'s.

    See :func:`erectctl.controllers.network_design.matched_rise_gains`; the equivalent
    gain is averaged (or maximised, ``which="max"``) along the references
    of ``cases``.  ``gains`` are the network controller's (nn_width, gamma);
    the result keeps everything but k2.
    """
    network = paper_network() if network is None else network
    return matched_rise_gains(network, reference_samples(cases, params, nominal), gains, which)


def uncertainty_samples(cases=CASES, controller="RISE-TAS", *, params=None, nominal=None,
                        gains=None):
    """Samples of the network input and of the lumped uncertainty along closed-loop runs.

    One run of ``controller`` per case (the training data of the paper's
    Section 3.3 procedure): the run's reference (4, N) and
    f = Delta_d / Jbar0 [rad/s^2] (:func:`erectctl.analysis.uncertainty.residual_series`),
    the lumped uncertainty in the units of the network output (rise_law
    applies Jbar0 W_hat^T h).

    Returns
    -------
    list of (case, t, ref, f)
    """
    params, nominal = resolve_models(params, nominal)
    out = []
    for case in cases:
        res = simulate(controller, case, params=params, nominal=nominal, gains=gains)
        f = residual_series(res, params, nominal, gains=gains)
        _t, ref = reference_inputs(case, params, nominal)
        n = min(ref.shape[1], res.t.size)
        out.append((case, res.t[:n], ref[:, :n], f[:n]))
    return out


_DESIGNS: dict[tuple[object, ...], NetworkDesign] = {}


def designed_network(cases: Sequence[int] = CASES, *, params: Parameters | None = None,
                     nominal: Parameters | None = None, gains: object = None,
                     samples: Sequence[tuple[Any, ...]] | None = None,
                     **options: float) -> NetworkDesign:
    """The Section 3.3 design of the hidden layer on the references of ``cases``.

    :func:`erectctl.controllers.network_design.design_network` on
    :func:`uncertainty_samples` of RISE-TAS runs (unless ``samples`` are
    given), with the input scaling and Gamma matched along
    :func:`reference_samples`.  The result of a call without ``samples`` is
    kept for the process (the design runs two simulations).

    Parameters
    ----------
    gains : Gains, optional
        The reference gains (RISE integral, the paper network's width and
        Gamma whose mean equivalent gain is matched).
    **options
        Passed to :func:`~erectctl.controllers.network_design.design_network`
        (candidates, seed, tolerance, n_blocks, width_factor).

    Returns
    -------
    NetworkDesign
        ``.network`` for ``centres=``, ``.gains(base)`` for the width and Gamma.
    """
    params, nominal = resolve_models(params, nominal)
    gains = coerce_gains("RISE-NN-TAS", gains)
    key = None
    if samples is None:
        key = (tuple(cases), params, nominal, gains, tuple(sorted(options.items())))
        if key in _DESIGNS:
            return _DESIGNS[key]
        samples = uncertainty_samples(cases, "RISE-TAS", params=params, nominal=nominal,
                                      gains=gains)
    design = design_network([(s[2], s[3]) for s in samples],
                            reference_samples(cases, params, nominal), gains=gains,
                            **options)
    if key is not None:
        _DESIGNS[key] = design
    return design


#: Hidden layers of RISE-NN-TAS that :func:`network_choice` knows.
CENTRES_CHOICES = ("paper", "designed")


def network_choice(centres="paper", params=None, nominal=None, gains=None):
    """(network, gains) of RISE-NN-TAS for ``centres`` in :data:`CENTRES_CHOICES`.

    ``"paper"``: the paper's centres and ``gains`` (default :class:`Gains`);
    ``"designed"``: :func:`designed_network` (K-means on the scaled input,
    Section 3.3), with its width and Gamma in the gains.

    Raises
    ------
    ParameterError
        For ``centres`` not in :data:`CENTRES_CHOICES`.
    """
    gains = Gains() if gains is None else gains
    if centres == "paper":
        return paper_network(), gains
    if centres == "designed":
        design = designed_network(params=params, nominal=nominal, gains=gains)
        return design.network, design.gains(gains)
    raise ParameterError(f"centres = {centres!r} is not one of {list(CENTRES_CHOICES)}")

