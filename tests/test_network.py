"""The RBF network (controllers/nn.py, network_design.py, analysis/network.py).

* the paper's network sees the raw input (offset 0, scale 1) and along the
  references its features are all ~1: the feature matrix has effective rank 1
  and the adaptation is one extra integral gain Gamma |h|^2 on z2 (issue 9);
* the gain-matched RISE-TAS raises k2 by that gain over (k_r + k_s);
* a designed network (K-means on the scaled input) has local features, recovers
  a function it can represent, and gets the paper network's mean gain;
* the controller vector carries the scaling to rise_law.
"""

import math

import numpy as np
import pytest

import erectctl
from erectctl import Gains, ParameterError
from erectctl.analysis import network as anet
from erectctl.controllers import network_design as nd
from erectctl.controllers import nn
from erectctl.controllers.gains import C_CENTRES, C_NN_N, C_NN_OFFSET, C_NN_SCALE, controller_vector


@pytest.fixture(scope="module")
def ref():
    return anet.reference_samples()


def test_paper_scaling_is_the_identity():
    chi = nn.network_input(0.3, 0.05, -0.01, np.zeros(4), np.ones(4))
    np.testing.assert_array_equal(chi, [1.0, 0.3, 0.05, -0.01])
    np.testing.assert_array_equal(nn.network_input_rate(0.05, -0.01, 0.002, np.ones(4)),
                                  [0.0, 0.05, -0.01, 0.002])


def test_paper_network_is_an_integrator(ref):
    """The issue's numbers: features within 0.94-0.997, singular values 1 : 3.6e-3 : 4e-6,
    equivalent gain ~4800 1/s^2 against the RISE integral's 250."""
    d = nd.network_diagnostic(nn.paper_network(), ref)
    assert 0.93 < d.h_min and d.h_max < 0.998
    assert d.effective_rank == 1 and d.relative[1] < 1e-2 and d.relative[2] < 1e-4
    g = Gains()
    assert d.gain_mean == pytest.approx(g.gamma * 5 * 0.97 ** 2, rel=0.03)
    assert d.rise_integral_gain == (g.k_r + g.k_s) * g.k2 == 250.0
    assert "effective rank 1" in d.summary()
    matched = nd.matched_rise_gains(nn.paper_network(), ref)
    assert matched.k2 == pytest.approx(g.k2 + d.gain_mean / (g.k_r + g.k_s), rel=1e-12)
    assert (matched.k1, matched.k_r, matched.k_s, matched.beta) == (g.k1, g.k_r, g.k_s, g.beta)
    assert anet.gain_matched_gains().k2 == pytest.approx(matched.k2)


def test_input_scaling_maps_the_references_to_the_unit_interval(ref):
    offset, scale = nd.input_scaling(ref)
    net = nn.RBFNetwork(centres=np.zeros((2, 4)), offset=offset, scale=scale)
    chi = np.array([nn.network_input(*ref[:3, i], net.offset, net.scale)
                    for i in range(0, ref.shape[1], 7)])
    assert np.all(chi[:, 0] == 0.0)
    assert chi[:, 1:].min() >= -1e-12 and chi[:, 1:].max() <= 1.0 + 1e-12


def test_scaled_feature_rate_is_the_time_derivative():
    t, r = anet.reference_inputs(1)
    offset, scale = nd.input_scaling(r)
    centres = np.array([[0.0, 0.2, 0.5, 0.5], [0.0, 0.7, 0.3, 0.6], [0.0, 0.5, 0.9, 0.4]])
    net = nn.RBFNetwork(centres=centres, offset=offset, scale=scale)
    flat, b = net.flat_centres(), 0.4
    H = nn.feature_matrix(net, r, b)
    Hd = np.array([nn.rbf_features_rate(nn.network_input(*r[:3, i], offset, scale),
                                        nn.network_input_rate(*r[1:4, i], scale), H[i], flat,
                                        b, net.n) for i in range(t.size)])
    num = np.gradient(H, t, axis=0)
    inner = slice(10, -10)
    assert np.max(np.abs(num[inner] - Hd[inner])) < 2e-2 * np.max(np.abs(Hd))


def test_design_recovers_a_function_it_can_represent(ref):
    """Samples of a function of the scaled reference: the design's validation error is
    far below the target's RMS, Gamma matches the paper network's mean equivalent gain,
    and the features are local (rank > 1)."""
    offset, scale = nd.input_scaling(ref)
    chi = np.array([nn.network_input(*ref[:3, i], offset, scale) for i in range(ref.shape[1])])
    f = np.sin(3.0 * chi[:, 1]) * 0.2 + 0.1 * chi[:, 2]
    design = nd.design_network([(ref, f)], ref, candidates=(3, 6, 10))
    assert design.chosen in (3, 6, 10)
    assert min(v[1] for v in design.errors.values()) < 0.2 * design.target_rms
    d = nd.network_diagnostic(design.network, ref, design.gains())
    paper = nd.network_diagnostic(nn.paper_network(), ref)
    assert d.gain_mean == pytest.approx(paper.gain_mean, rel=1e-9)
    assert d.effective_rank > 1 and d.h_min < 0.5
    assert design.gains().nn_width == design.width == pytest.approx(
        nd.nearest_neighbour_width(design.network.centres))


def test_controller_vector_carries_the_network():
    nominal = erectctl.nominal_parameters()
    net = nn.RBFNetwork(centres=np.full((3, 4), 0.25), offset=np.array([1.0, 0, 0, -0.1]),
                        scale=np.array([1.0, 1.5, 0.1, 0.2]))
    cp = controller_vector(Gains(), nominal, centres=net)
    assert cp[C_NN_N] == 3
    np.testing.assert_array_equal(cp[C_NN_OFFSET:C_NN_OFFSET + 4], net.offset)
    np.testing.assert_array_equal(cp[C_NN_SCALE:C_NN_SCALE + 4], net.scale)
    np.testing.assert_array_equal(cp[C_CENTRES:C_CENTRES + 12], net.centres.ravel())
    plain = controller_vector(Gains(), nominal)          # bare paper centres: no scaling
    np.testing.assert_array_equal(plain[C_NN_SCALE:C_NN_SCALE + 4], np.ones(4))
    np.testing.assert_array_equal(plain[C_CENTRES:C_CENTRES + 20], nn.paper_centres().ravel())


@pytest.mark.parametrize("kwargs", [dict(centres=np.zeros((3, 3))),
                                    dict(centres=np.zeros((17, 4))),
                                    dict(scale=np.array([1.0, 0.0, 1.0, 1.0])),
                                    dict(offset=np.array([math.nan, 0, 0, 0]))])
def test_bad_networks(kwargs):
    args = dict(centres=np.zeros((3, 4)), offset=np.zeros(4), scale=np.ones(4))
    args.update(kwargs)
    with pytest.raises(ParameterError):
        nn.RBFNetwork(**args)
