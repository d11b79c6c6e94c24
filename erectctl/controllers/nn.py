"""The RBF neural network of the RISE-NN-TAS controller (paper Section 3.2, Eqs. 29-33).

Network input (our reading of the garbled Eq. 30, which calls chi
four-dimensional but prints three entries): the raw input is
[1, x1d, dx1d, ddx1d], all from the desired trajectory, so that h and its
time derivative are known exactly.  ddx1d is the fourth entry because the
inertial part of the uncertainty, -Delta_J ddx1d of Eq. 27, depends on it.
The network sees it scaled, chi_i = (raw_i - offset_i) / scale_i
(:func:`network_input`); the paper's network has offset 0 and scale 1.
Gaussian units h_j = exp(-||chi - c_j||^2 / (2 b_j^2)); the paper's centres
c_j = [-1, -0.5, 0, 0.5, 1] are scalars, read as c_j times the all-ones
vector; Gamma = gamma I with one entry per neuron (the paper prints four
entries for five neurons).

A hidden layer is an :class:`RBFNetwork` (centres and input scaling);
:func:`paper_network` is the paper's (its centres, unscaled input, b = 10
in the gains).  Its features along a reference are :func:`feature_matrix`.
What needs the gains as well -- the feature diagnostic, the matched RISE
gains and the Section 3.3 design of the centres -- is
:mod:`erectctl.controllers.network_design`: :mod:`erectctl.controllers.gains`
imports this module (its controller vector packs the centres), and this
module imports nothing of the gains.

Layer: controllers.  Imports numpy only.
"""

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit
from ..errors import ParameterError

__all__ = ["N_INPUT", "MAX_NEURONS", "paper_centres", "rbf_features", "rbf_features_rate",
           "network_input", "network_input_rate", "RBFNetwork", "paper_network",
           "scaled_inputs", "feature_matrix"]

#: Dimension of the network input chi.
N_INPUT = 4
#: Largest number of neurons a controller vector has room for.
MAX_NEURONS = 16


def paper_centres():
    """The paper's five centres c_j = [-1, -0.5, 0, 0.5, 1] (times ones), shape (5, 4)."""
    return np.outer(np.array([-1.0, -0.5, 0.0, 0.5, 1.0]), np.ones(N_INPUT))


@njit
def network_input(x1d, dx1d, ddx1d, offset, scale):
    """Scaled network input chi_i = (raw_i - offset_i) / scale_i [-].

    raw = [1, x1d, dx1d, ddx1d] [-, rad, rad/s, rad/s^2]; ``offset`` and
    ``scale`` have N_INPUT entries.  The paper's network has offset 0 and
    scale 1 (chi = raw); a designed network
    (:func:`~erectctl.controllers.network_design.input_scaling`) maps each entry to
    [0, 1] along the reference and the constant entry to 0.
    """
    chi = np.empty(N_INPUT)
    chi[0] = (1.0 - offset[0]) / scale[0]
    chi[1] = (x1d - offset[1]) / scale[1]
    chi[2] = (dx1d - offset[2]) / scale[2]
    chi[3] = (ddx1d - offset[3]) / scale[3]
    return chi


@njit
def network_input_rate(dx1d, ddx1d, dddx1d, scale):
    """Time derivative of :func:`network_input` [1/s]."""
    chi_dot = np.empty(N_INPUT)
    chi_dot[0] = 0.0
    chi_dot[1] = dx1d / scale[1]
    chi_dot[2] = ddx1d / scale[2]
    chi_dot[3] = dddx1d / scale[3]
    return chi_dot


@njit
def rbf_features(chi, centres, width, n):
    """Gaussian features h_j(chi), j < n, of Eq. 30 [-].

    Parameters
    ----------
    chi : ndarray (4,)
    centres : ndarray (MAX_NEURONS * 4,)
        Row-major centres; only the first n rows are used.
    width : float
        b_j (the same for every neuron) [-].
    n : int
        Number of neurons.
    """
    h = np.empty(n)
    inv = 1.0 / (2.0 * width * width)
    for j in range(n):
        acc = 0.0
        for i in range(N_INPUT):
            e = chi[i] - centres[j * N_INPUT + i]
            acc += e * e
        h[j] = math.exp(-acc * inv)
    return h


@njit
def rbf_features_rate(chi, chi_dot, h, centres, width, n):
    """dh_j/dt = -h_j (chi - c_j) . chi_dot / b^2 [1/s]."""
    hd = np.empty(n)
    inv = 1.0 / (width * width)
    for j in range(n):
        acc = 0.0
        for i in range(N_INPUT):
            acc += (chi[i] - centres[j * N_INPUT + i]) * chi_dot[i]
        hd[j] = -h[j] * acc * inv
    return hd


# ---------------------------------------------------------------------------
# Networks with their input scaling and their features along a reference.
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class RBFNetwork:
    """Hidden layer of an RBF network: centres in scaled input units and the scaling.

    chi = (raw - offset) / scale with raw = [1, x1d, dx1d, ddx1d]
    (:func:`network_input`).  The width b and the adaptation rate Gamma stay
    in :class:`erectctl.Gains` (``nn_width``, ``gamma``); a
    :class:`~erectctl.controllers.network_design.NetworkDesign` carries the ones it
    was designed with.

    Attributes
    ----------
    centres : ndarray (n, 4)
    offset, scale : ndarray (4,)
    label : str
    """

    centres: np.ndarray
    offset: np.ndarray
    scale: np.ndarray
    label: str = "network"

    def __post_init__(self):
        c = np.array(self.centres, dtype=float)
        off = np.array(self.offset, dtype=float)
        sc = np.array(self.scale, dtype=float)
        if c.ndim != 2 or c.shape[1] != N_INPUT or not 1 <= c.shape[0] <= MAX_NEURONS:
            raise ParameterError(f"centres must have shape (n, {N_INPUT}) with 1 <= n <= "
                                 f"{MAX_NEURONS}, got {c.shape}")
        if off.shape != (N_INPUT,) or sc.shape != (N_INPUT,):
            raise ParameterError(f"offset and scale must have {N_INPUT} entries, got "
                                 f"{off.shape} and {sc.shape}")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(off)) and np.all(np.isfinite(sc))
                and np.all(sc > 0.0)):
            raise ParameterError("network centres, offset and scale must be finite and the "
                                 "scale positive")
        for name, value in (("centres", c), ("offset", off), ("scale", sc)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n(self):
        """Number of neurons."""
        return int(self.centres.shape[0])

    def flat_centres(self):
        """Centres as the row-major vector of MAX_NEURONS * N_INPUT entries rise_law reads."""
        flat = np.zeros(MAX_NEURONS * N_INPUT)
        flat[:self.centres.size] = self.centres.ravel()
        return flat


def paper_network():
    """The paper's five centres with the unscaled input (offset 0, scale 1)."""
    return RBFNetwork(centres=paper_centres(), offset=np.zeros(N_INPUT),
                      scale=np.ones(N_INPUT), label="paper")


def scaled_inputs(network, ref):
    """Scaled inputs chi (N, 4) of ``network`` at the reference samples ``ref`` (>= 3, N)."""
    off, sc = network.offset, network.scale
    return np.array([network_input(ref[0, i], ref[1, i], ref[2, i], off, sc)
                     for i in range(ref.shape[1])]).reshape(-1, N_INPUT)


def feature_matrix(network, ref, width):
    """Features h_j(chi(t)) of ``network`` along sampled reference values.

    Parameters
    ----------
    network : RBFNetwork
    ref : ndarray (>= 3, N)
        Rows x1d [rad], dx1d [rad/s], ddx1d [rad/s^2].
    width : float
        b [-] (scaled input units).

    Returns
    -------
    ndarray (N, n)
    """
    ref = np.asarray(ref, dtype=float)
    flat = network.flat_centres()
    chi = scaled_inputs(network, ref)
    return np.array([rbf_features(c, flat, width, network.n) for c in chi]).reshape(
        -1, network.n)
