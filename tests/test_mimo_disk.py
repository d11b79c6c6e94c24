"""The multiloop (MIMO) disk margin of erectctl.analysis.mimo_disk_margin (issue 19, part 1).

Perturbing both channels at once can only cost margin: each loop-at-a-time
perturbation (one channel changed, the other nominal) is one member of the
multiloop set, so the multiloop alpha is at most the loop-at-a-time alpha of
each channel in the same coordinates.  The spinning satellite of Doyle
(1986), also the first example of Seiler, Packard and Gahinet, "An
Introduction to Disk Margins" (IEEE Control Systems 2020), shows how much it
can cost, and its alpha has a closed form to check slycot's mu bound against.
"""

import math

import numpy as np
import pytest

from erectctl import ParameterError
from erectctl import analysis as an
from erectctl.analysis.frequency import mimo_disk_margin, siso_loops, siso_margins

A_SPIN = 10.0


def _satellite(a=A_SPIN):
    """L(s) = [[s - a^2, a (s + 1)], [-a (s + 1), s - a^2]] / (s^2 + a^2) as (A, B, C, D).

    Minimal realisation: x = (q1, q2), q_dot = [[0, a], [-a, 0]] q + u,
    y = [[1, a], [-a, 1]] q (the satellite's spin coupling, unit controller).
    """
    A = np.array([[0.0, a], [-a, 0.0]])
    B = np.eye(2)
    C = np.array([[1.0, a], [-a, 1.0]])
    return A, B, C, np.zeros((2, 2))


def _satellite_alpha(a=A_SPIN):
    """The closed form of the multiloop disk margin of the satellite.

    With K = I, S = (I + L)^-1 = [[s, -a], [a, s]] / (s + 1), so
    M = S - I/2 = p I + q J with p = (s - 1) / (2 (s + 1)), q = a / (s + 1)
    and J the rotation by 90 deg.  M is normal, its eigenvalues p +- j q, so
    its structured singular value over diagonal complex perturbations is its
    spectral radius (the lower bound rho(M) and the upper bound sigma_max(M)
    coincide): mu(jw)^2 = (1/4 + (w/2 + a)^2) / (1 + w^2), largest where
    w^2 + 2 a w - 1 = 0.  alpha = 1 / max_w mu.
    """
    w = -a + math.sqrt(a * a + 1.0)
    mu2 = (0.25 + (0.5 * w + a) ** 2) / (1.0 + w * w)
    return 1.0 / math.sqrt(mu2), w


def test_satellite_multiloop_margin_matches_the_hand_computation():
    alpha, w_peak = _satellite_alpha()
    omega = np.union1d(np.logspace(-3.0, 3.0, 601), [w_peak])
    m = mimo_disk_margin(_satellite(), omega)
    assert m["disk_margin"] == pytest.approx(alpha, rel=1e-6)
    assert alpha == pytest.approx(0.09975, abs=1e-5)        # Seiler et al.: 0.0997
    # the disk's gain interval and phase from alpha (skew 0)
    gmin, gmax = m["disk_gain_margin"]
    assert gmin * gmax == pytest.approx(1.0)
    assert gmax == pytest.approx((2 + alpha) / (2 - alpha))
    assert m["disk_phase_margin_deg"] == pytest.approx(math.degrees(2 * math.atan(alpha / 2)))


def test_satellite_loops_one_at_a_time_hide_the_coupling():
    """Each loop broken alone is 1/s (alpha = 2, a half plane): the coupling is invisible."""
    G = tuple(-M if i in (1, 3) else M for i, M in enumerate(_satellite()))  # L = -G
    omega = np.logspace(-3.0, 3.0, 601)
    multi = mimo_disk_margin(_satellite(), omega)["disk_margin"]
    for name in ("u1", "u2"):
        alone = siso_margins(siso_loops(G)[name], omega, closed_stable=True)
        assert alone["disk_margin"] == pytest.approx(2.0, rel=1e-6)
        assert multi < 0.06 * alone["disk_margin"]


@pytest.fixture(scope="module", params=[("RISE-TAS", "in_motion"), ("RISE-TAS", "at_rest"),
                                        ("PID-CC", "in_motion"), ("PID-CC", "at_rest")],
                ids=lambda p: "-".join(p))
def loop_margins(request):
    controller, treatment = request.param
    return an.margins(math.radians(30.0), controller, treatment=treatment)


def test_multiloop_margin_is_at_most_each_loop_at_a_time_margin(loop_margins):
    """In the same coordinates; 1e-3 relative is the pole-refined grids' difference.

    The loop-at-a-time and the multiloop margins are each read on the
    default grid refined around the poles of their own closed loop, so
    their maxima are taken on slightly different frequencies.
    """
    m = loop_margins
    assert m["closed_loop_stable"]
    for key, loops in (("mimo", ("u1", "u2")), ("mimo_mode", ("common", "differential"))):
        alpha = m[key]["disk_margin"]
        assert alpha > 0.0
        for loop in loops:
            assert alpha <= m["loops"][loop]["disk_margin"] * (1.0 + 1e-3), (key, loop)
    # the erection loop carries the weakness: common and multiloop agree
    # within 1.5 % (the differential loop is far stronger)
    common = m["loops"]["common"]["disk_margin"]
    assert m["mimo_mode"]["disk_margin"] == pytest.approx(common, rel=1.5e-2)


def test_margins_table_carries_the_multiloop_margins():
    rows = an.margins_table((30.0,), "PID-CC", as_frame=False, treatment="at_rest")
    m = an.margins(math.radians(30.0), "PID-CC", treatment="at_rest")
    assert len(rows) == 4
    for r in rows:
        assert r["mimo_disk_margin"] == m["mimo"]["disk_margin"]
        assert r["mimo_mode_disk_margin"] == m["mimo_mode"]["disk_margin"]


def test_unknown_coordinates_name_the_field():
    with pytest.raises(ParameterError, match="coordinates"):
        mimo_disk_margin(_satellite(), np.logspace(-1, 1, 5), coordinates="polar")
