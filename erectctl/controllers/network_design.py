"""Design of the RBF network against the gains: its diagnostic, matched gains, Section 3.3.

What needs both the network (:mod:`erectctl.controllers.nn`) and the gains
(:mod:`erectctl.controllers.gains`, whose controller vector packs the
network's centres):

* :func:`network_diagnostic`: the singular values of the feature matrix
  along a reference and the network's equivalent integral gain
  Gamma |h|^2 (:class:`NetworkDiagnostic`).  For the paper's network the
  feature matrix has effective rank 1: the adaptation acts as one extra
  integral gain on z2 (docs/model.md Section 9);
* :func:`matched_rise_gains`: RISE-TAS gains whose integral matches the
  RISE integral plus the network;
* :func:`design_network`: the paper's Section 3.3 procedure done with a
  scaled input -- K-means (Eq. 31) on samples of the scaled input along the
  reference (:func:`input_scaling`), the number of neurons chosen by the
  validation error of the estimated uncertainty (time blocks), widths from
  the centre spacing (:func:`nearest_neighbour_width`), and Gamma matched on
  the mean equivalent gain of a reference network (:class:`NetworkDesign`).

The functions here are pure (arrays in, arrays out); the drivers that run
simulations to get the samples live in :mod:`erectctl.analysis.network`.

Layer: controllers.  Imports the network and the gains of this layer, numpy
and scipy.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .gainfile import coerce_gains
from .nn import (MAX_NEURONS, N_INPUT, RBFNetwork, feature_matrix, paper_network,
                 rbf_features, scaled_inputs)

__all__ = ["NetworkDiagnostic", "network_diagnostic", "matched_rise_gains", "input_scaling",
           "nearest_neighbour_width", "NetworkDesign", "design_network"]


@dataclass(frozen=True)
class NetworkDiagnostic:
    """What a network's features look like along a reference (:func:`network_diagnostic`).

    Attributes
    ----------
    label : str
        The network's label.
    h_min, h_max : float
        Range of all features over the samples [-].
    singular_values : ndarray
        Singular values of the feature matrix H (N x n) [-].
    rms_singular_values : ndarray
        singular_values / sqrt(N): independent of the sampling rate.
    relative : ndarray
        singular_values / singular_values[0].
    effective_rank : int
        Number of singular values above 1e-2 of the largest.
    gain_mean, gain_min, gain_max : float
        Equivalent integral gain g(t) = Gamma |h(t)|^2 over the samples
        [1/s^2, in the normalisation of rise_law: it multiplies z2 like
        (k_r + k_s) k2 does in the RISE integral].
    rise_integral_gain : float
        (k_r + k_s) k2 of the gains, for comparison [1/s^2].
    n_samples : int
    """

    label: str
    h_min: float
    h_max: float
    singular_values: np.ndarray
    rms_singular_values: np.ndarray
    relative: np.ndarray
    effective_rank: int
    gain_mean: float
    gain_min: float
    gain_max: float
    rise_integral_gain: float
    n_samples: int

    def summary(self):
        """One line for a report."""
        rel = ", ".join(f"{x:.2g}" for x in self.relative)
        rms = ", ".join(f"{x:.3g}" for x in self.rms_singular_values)
        return (f"{self.label} network: h in [{self.h_min:.3g}, {self.h_max:.3g}]; singular "
                f"values of H / sqrt(N) ({self.n_samples} samples): {rms} (relative {rel}; "
                f"effective rank {self.effective_rank}); equivalent integral gain "
                f"Gamma |h|^2: mean {self.gain_mean:.4g}, min {self.gain_min:.4g}, max "
                f"{self.gain_max:.4g} 1/s^2 (RISE integral (k_r + k_s) k2 = "
                f"{self.rise_integral_gain:.4g} 1/s^2)")


def network_diagnostic(network, ref, gains=None):
    """Singular values of the feature matrix and the network's equivalent integral gain.

    Why an equivalent integral gain.  With W_hat_dot = Gamma h z2 (Eq. 33)
    and W_hat(0) = 0 the network output is

        W_hat(t)^T h(t) = integral_0^t Gamma h(t)^T h(s) z2(s) ds,

    and the controller applies it exactly where the RISE integral I sits
    (F_t = ... - Jbar0 [W_hat^T h + (k_r + k_s) z2 + I], I_dot =
    (k_r + k_s) k2 z2 + beta sgn z2).  Its rate is
    d/dt (W_hat^T h) = Gamma |h|^2 z2 + W_hat^T h_dot: when h barely changes
    (h_dot ~ 0, h(s) ~ h(t)) the network *is* a second integral of z2 with
    gain g = Gamma |h|^2 [1/s^2], adding to the RISE integral's
    (k_r + k_s) k2.  The feature matrix tells whether h does change: if its
    singular values beyond the first are tiny, every h(t) is (nearly) one
    fixed vector times a scalar and the network can represent nothing but
    that one direction -- a constant, learned by integration.

    Parameters
    ----------
    network : RBFNetwork
    ref : ndarray (>= 3, N)
        Samples of the reference (x1d, dx1d, ddx1d rows), e.g. from
        :func:`erectctl.analysis.network.reference_samples`.
    gains : Gains, optional
        For b (``nn_width``), Gamma and (k_r + k_s) k2 (default :class:`Gains`).

    Returns
    -------
    NetworkDiagnostic
    """
    gains = coerce_gains("RISE-NN-TAS", gains)
    H = feature_matrix(network, ref, gains.nn_width)
    sv = np.linalg.svd(H, compute_uv=False)
    g = gains.gamma * np.sum(H * H, axis=1)
    return NetworkDiagnostic(
        label=network.label, h_min=float(H.min()), h_max=float(H.max()), singular_values=sv,
        rms_singular_values=sv / math.sqrt(H.shape[0]), relative=sv / sv[0],
        effective_rank=int(np.sum(sv > 1e-2 * sv[0])), gain_mean=float(g.mean()),
        gain_min=float(g.min()), gain_max=float(g.max()),
        rise_integral_gain=(gains.k_r + gains.k_s) * gains.k2, n_samples=H.shape[0])


def matched_rise_gains(network, ref, gains=None, which="mean"):
    """RISE-TAS gains whose integral matches RISE-NN-TAS's RISE integral plus its network.

    Matching, in rise_law's normalisation: the network adds the integral
    gain g = Gamma |h|^2 on z2 (its mean along ``ref``, see
    :func:`network_diagnostic`) to the RISE integral's (k_r + k_s) k2;
    RISE-TAS gets the same total by raising k2 alone,

        k2' = k2 + g / (k_r + k_s),

    leaving k1, k_r, k_s (the proportional action (k_r + k_s) z2) and beta
    as they are.  k2 appears nowhere else in the law (z2 = z1_dot + k1 z1
    uses k1), so this changes exactly the integral gain.

    Parameters
    ----------
    network : RBFNetwork
    ref : ndarray (>= 3, N)
    gains : Gains, optional
        The network controller's gains (nn_width, gamma; default :class:`Gains`).
    which : {"mean", "max"}
        Match the mean or the largest equivalent gain along ``ref``.

    Returns
    -------
    Gains
        ``gains`` with k2 replaced.
    """
    gains = coerce_gains("RISE-NN-TAS", gains)
    if which not in ("mean", "max"):
        raise ParameterError(f"which = {which!r} is not one of ['mean', 'max']")
    diag = network_diagnostic(network, ref, gains)
    g = diag.gain_mean if which == "mean" else diag.gain_max
    return dataclasses.replace(gains, k2=gains.k2 + g / (gains.k_r + gains.k_s))


def input_scaling(ref):
    """Offset and scale that map each network input to [0, 1] along ``ref``.

    The constant entry 1 of the raw input gets offset 1 (so it is 0 for every
    sample and every K-means centre): a constant shared by all inputs only
    multiplies each Gaussian by a fixed factor exp(-(1 - c_j0)^2 / 2b^2),
    which the weight W_j absorbs -- it carries no information and only
    rescales that neuron's adaptation rate.

    Parameters
    ----------
    ref : ndarray (>= 3, N)
        Samples of x1d, dx1d, ddx1d.

    Returns
    -------
    offset, scale : ndarray (4,)
    """
    ref = np.asarray(ref, dtype=float)
    lo, hi = ref[:3].min(axis=1), ref[:3].max(axis=1)
    offset = np.concatenate([[1.0], lo])
    scale = np.concatenate([[1.0], np.where(hi > lo, hi - lo, 1.0)])
    return offset, scale


def nearest_neighbour_width(centres):
    """Mean distance of each centre to its nearest other centre [-]."""
    c = np.asarray(centres, dtype=float)
    if c.shape[0] < 2:
        raise ParameterError("nearest_neighbour_width needs at least two centres")
    d = np.sqrt(((c[:, None, :] - c[None, :, :]) ** 2).sum(axis=2))
    np.fill_diagonal(d, np.inf)
    return float(d.min(axis=1).mean())


@dataclass(frozen=True, eq=False)
class NetworkDesign:
    """Result of :func:`design_network`.

    Attributes
    ----------
    network : RBFNetwork
    width : float
        b from the centre spacing [-] (scaled input units).
    gamma : float
        Adaptation rate giving the same mean equivalent integral gain as
        the reference network [-].
    errors : dict
        {n: (training RMS, validation RMS)} of the least-squares fit of the
        normalised lumped uncertainty [rad/s^2] for each candidate.
    chosen : int
        Number of neurons chosen.
    fit_weights : ndarray
        Least-squares weights of the chosen network on all samples.
    target_rms : float
        RMS of the target [rad/s^2] (the error of W = 0).
    """

    network: RBFNetwork
    width: float
    gamma: float
    errors: dict
    chosen: int
    fit_weights: np.ndarray
    target_rms: float

    def gains(self, base=None):
        """``base`` (default :class:`Gains`) with nn_width and gamma of this design."""
        base = coerce_gains("RISE-NN-TAS", base)
        return dataclasses.replace(base, nn_width=self.width, gamma=self.gamma)


def design_network(samples, reference_ref, *, gains=None, reference=None,
                   candidates=(3, 4, 5, 6, 8, 10, 12, 16), seed=0, tolerance=0.02,
                   n_blocks=10, width_factor=1.0):
    """The Section 3.3 design: K-means centres on scaled inputs, n by estimation error.

    1. Scale the input (:func:`input_scaling` over ``reference_ref``): each
       entry of chi to [0, 1] along the references, the constant entry to 0.
    2. For each candidate n: K-means (``scipy.cluster.vq.kmeans2``,
       k-means++ initialisation, fixed seed) on the scaled samples; width
       b = ``width_factor`` times the mean nearest-neighbour distance of the
       centres; output weights by least squares of the sampled uncertainty
       on the training samples; RMS error on the validation samples.
       Train/validation: each run is cut into ``n_blocks`` contiguous time
       blocks, the even ones train, the odd ones validate (alternate samples
       would only test interpolation over one sampling interval).
    3. Keep the smallest n whose validation error is within ``tolerance``
       (relative) of the best (the paper: the number of neurons from the
       estimation error).
    4. Gamma: the same mean equivalent integral gain mean(Gamma |h|^2) along
       ``reference_ref`` as ``reference`` (default the paper's network with
       ``gains``), so that the designed network is not simply a stronger
       integrator.

    Parameters
    ----------
    samples : sequence of (ref, f)
        Per run: the reference (>= 3, N) [rad, rad/s, rad/s^2] and the
        uncertainty to learn f (N,) [rad/s^2] in the network's output units
        (:func:`erectctl.analysis.network.uncertainty_samples`).
    reference_ref : ndarray (>= 3, M)
        Reference samples for the scaling and the gain matching.
    gains : Gains, optional
    reference : RBFNetwork, optional
        Network whose mean equivalent gain is matched (default :func:`paper_network`).
    candidates : sequence of int
    seed : int
    tolerance : float
    n_blocks : int
    width_factor : float

    Returns
    -------
    NetworkDesign
    """
    from scipy.cluster.vq import kmeans2

    gains = coerce_gains("RISE-NN-TAS", gains)
    reference = paper_network() if reference is None else reference
    offset, scale = input_scaling(reference_ref)
    probe = RBFNetwork(centres=np.zeros((1, N_INPUT)), offset=offset, scale=scale)
    chis, fs, train, valid = [], [], [], []
    for ref, f in samples:
        ref, f = np.asarray(ref, dtype=float), np.asarray(f, dtype=float)
        if ref.ndim != 2 or ref.shape[0] < 3 or f.shape != (ref.shape[1],):
            raise ParameterError(f"design_network: a sample needs ref (>= 3, N) and f (N,), "
                                 f"got {ref.shape} and {f.shape}")
        chi = scaled_inputs(probe, ref)
        block = np.minimum((np.arange(chi.shape[0]) * n_blocks) // chi.shape[0], n_blocks - 1)
        chis.append(chi)
        fs.append(f)
        train.append(block % 2 == 0)
        valid.append(block % 2 == 1)
    chi, f = np.concatenate(chis), np.concatenate(fs)
    train, valid = np.concatenate(train), np.concatenate(valid)
    if not (np.all(np.isfinite(chi)) and np.all(np.isfinite(f))):
        raise ParameterError("design_network: samples must be finite")
    rng = np.random.default_rng(seed)
    errors, designs = {}, {}
    for k in candidates:
        if not 2 <= k <= MAX_NEURONS or k > chi.shape[0] // 4:
            raise ParameterError(f"design_network: {k} neurons is outside "
                                 f"[2, min({MAX_NEURONS}, N/4 = {chi.shape[0] // 4})]")
        centres, _labels = kmeans2(chi, k, minit="++", seed=rng)
        b = width_factor * nearest_neighbour_width(centres)
        net = RBFNetwork(centres=centres, offset=offset, scale=scale, label="designed")
        flat = net.flat_centres()
        H = np.array([rbf_features(c, flat, b, k) for c in chi])
        w, *_ = np.linalg.lstsq(H[train], f[train], rcond=None)
        errors[k] = (float(np.sqrt(np.mean((H[train] @ w - f[train]) ** 2))),
                     float(np.sqrt(np.mean((H[valid] @ w - f[valid]) ** 2))))
        designs[k] = (net, b)
    best = min(v[1] for v in errors.values())
    chosen = min(k for k in candidates if errors[k][1] <= best * (1.0 + tolerance))
    net, b = designs[chosen]
    flat = net.flat_centres()
    H = np.array([rbf_features(c, flat, b, chosen) for c in chi])
    w_all, *_ = np.linalg.lstsq(H, f, rcond=None)
    ref_gain = network_diagnostic(reference, reference_ref, gains).gain_mean
    h2 = np.mean(np.sum(feature_matrix(net, reference_ref, b) ** 2, axis=1))
    return NetworkDesign(network=net, width=float(b), gamma=float(ref_gain / h2),
                         errors=errors, chosen=chosen, fit_weights=w_all,
                         target_rms=float(np.sqrt(np.mean(f ** 2))))
