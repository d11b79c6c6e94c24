"""The anti-windup option of the RISE family (ours, not the paper's; default off).

The law is called directly with a crafted state whose pump command is placed
beyond or below the nominal limit u_max; the option off must leave every run
as it was; the compiled engine, the python-control blocks and the sampled
loop must run the same equation.
"""

import math

import numpy as np
import pytest

import erectctl
from erectctl import Gains, ParameterError
from erectctl import controllers as ctl
from erectctl.controllers.gainfile import GainSet
from erectctl.controllers.nn import paper_centres
from erectctl.controllers.paper import RISE_TAS_OUTPUTS, rise_tas_law
from erectctl.controllers.rise import rise_law_at
from erectctl.model import packing as L
from erectctl.model.kinematics import extension_and_lever_arm

NOMINAL = erectctl.nominal_parameters()
U_MAX = NOMINAL.pump.u_max
WIDTH = Gains().anti_windup_width
REF = np.array([math.radians(35.0), 0.07, 0.02, -0.004])
MEAS_P = (12e6, 1.5e6, 11e6, 1.4e6)
#: Largest fraction of the rates left (removed) at one band half-width beyond (below) u_max.
BAND_TOL = 0.5 * (1.0 - math.tanh(3.0)) * (1.0 + 1e-6)


def _vector(kind, mode):
    return ctl.controller_vector(Gains(anti_windup=mode), NOMINAL,
                                 use_network=kind == "RISE-NN-TAS", robust=kind != "RFC-TAS")


def _law(xc, z2, cp):
    meas = np.array([REF[0], REF[1] + z2, *MEAS_P])
    y = np.empty(len(RISE_TAS_OUTPUTS))
    dxc = np.empty(xc.size)
    rise_tas_law(0.0, xc, REF, meas, cp, y, dxc)
    return y, dxc


def _state_for(kind, z2, u_target):
    """A state (RISE integral chosen) whose larger law command (option off) is u_target [V]."""
    n = len(paper_centres()) if kind == "RISE-NN-TAS" else 0
    xc = np.zeros(ctl.rise_state_size(n))
    xc[ctl.rise.RISE_FIXED_STATES:] = np.linspace(-0.3, 0.3, n)
    cp = _vector(kind, "off")

    def larger(integral):
        x = xc.copy()
        x[0] = integral
        y, _ = _law(x, z2, cp)
        return y[0] if abs(y[0]) >= abs(y[1]) else y[1]

    # the commands are affine in the integral; the larger one is then found by bisection
    lo, hi = -1e4, 1e4
    assert (larger(lo) - u_target) * (larger(hi) - u_target) < 0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if (larger(mid) - u_target) * (larger(lo) - u_target) > 0:
            lo = mid
        else:
            hi = mid
    xc[0] = 0.5 * (lo + hi)
    assert larger(xc[0]) == pytest.approx(u_target, abs=1e-6)
    return xc


def _integral_slots(dxc):
    return np.concatenate([[dxc[0]], dxc[ctl.rise.RISE_FIXED_STATES:]])


@pytest.mark.parametrize("kind", ["RISE-NN-TAS", "RISE-TAS"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("beyond", [1.0, 2.0, 20.0])
def test_winding_rates_stop_beyond_the_band(kind, sign, beyond):
    """|u| > u_max + width with z2 u < 0: the integral and weight rates are frozen."""
    z2 = -sign * 0.01
    xc = _state_for(kind, z2, sign * (U_MAX + beyond * WIDTH))
    y_off, d_off = _law(xc, z2, _vector(kind, "off"))
    y_on, d_on = _law(xc, z2, _vector(kind, "freeze"))
    raw = _integral_slots(d_off)
    assert np.all(np.abs(raw) > 0)
    assert np.all(np.abs(_integral_slots(d_on)) <= BAND_TOL * np.abs(raw))
    np.testing.assert_array_equal(d_on[1:3], d_off[1:3])        # impact memories untouched
    # F_t unchanged; F_t_dot loses the thrust rate of the frozen integral actions
    assert y_on[2] == y_off[2]
    f = ctl.anti_windup_factor(y_off[0], y_off[1], z2, U_MAX, WIDTH)
    pn = _vector(kind, "off")[ctl.C_NOMINAL:]
    theta = REF[0]
    xp, tau, dtau = extension_and_lever_arm(theta, pn[L.MECH_L1:L.MECH_L6 + 1])
    areas = ctl.nominal_areas(xp, pn, Gains().eps_stage)
    _out, _d, rate = rise_law_at(xc, REF, np.array([theta, REF[1] + z2, *MEAS_P]),
                                 _vector(kind, "off"), xp, tau, dtau, areas)
    assert y_on[3] - y_off[3] == pytest.approx(f * rate, rel=1e-9)


@pytest.mark.parametrize("kind", ["RISE-NN-TAS", "RISE-TAS"])
@pytest.mark.parametrize("below", [1.0, 3.0, 60.0])
def test_rates_unchanged_below_the_band(kind, below):
    """|u| < u_max - width: the rates are the paper's (exactly so well inside the band)."""
    z2 = -0.01
    xc = _state_for(kind, z2, U_MAX - below * WIDTH)
    y_off, d_off = _law(xc, z2, _vector(kind, "off"))
    y_on, d_on = _law(xc, z2, _vector(kind, "freeze"))
    np.testing.assert_allclose(d_on, d_off, rtol=BAND_TOL)
    if below >= 10.0:
        np.testing.assert_array_equal(d_on, d_off)
        np.testing.assert_array_equal(y_on, y_off)


@pytest.mark.parametrize("kind", ["RISE-NN-TAS", "RISE-TAS"])
def test_unwinding_is_free_beyond_the_limit(kind):
    """|u| > u_max but z2 u > 0 (the integrals move the command back): nothing changes."""
    z2 = 0.01
    xc = _state_for(kind, z2, U_MAX + 20.0 * WIDTH)
    y_off, d_off = _law(xc, z2, _vector(kind, "off"))
    y_on, d_on = _law(xc, z2, _vector(kind, "freeze"))
    np.testing.assert_array_equal(d_on, d_off)
    np.testing.assert_array_equal(y_on, y_off)


def test_factor_is_the_smooth_step_of_the_larger_command():
    f = ctl.anti_windup_factor
    assert f(U_MAX, 0.0, -1.0, U_MAX, WIDTH) == pytest.approx(0.5)
    assert f(0.0, -U_MAX - WIDTH, 1.0, U_MAX, WIDTH) == pytest.approx(1.0 - BAND_TOL, abs=1e-8)
    assert f(U_MAX - WIDTH, 0.0, -1.0, U_MAX, WIDTH) == pytest.approx(BAND_TOL, rel=1e-5)
    assert f(50.0, 1.0, 1.0, U_MAX, WIDTH) == 0.0                  # unwinding
    assert f(50.0, 1.0, 0.0, U_MAX, WIDTH) == 0.0                  # z2 = 0


@pytest.mark.parametrize("kind", ["RISE-NN-TAS", "RISE-TAS", "RFC-TAS"])
def test_option_off_is_the_default_and_bit_identical(kind):
    base = erectctl.simulate(kind, 1, t_final=1.5)
    off = erectctl.simulate(kind, 1, t_final=1.5, gains=Gains(anti_windup="off"))
    np.testing.assert_array_equal(base.t, off.t)
    for name, values in base.signals.items():
        np.testing.assert_array_equal(values, off.signals[name], err_msg=name)
    assert Gains().anti_windup == "off"
    assert ctl.controller_vector(Gains(), NOMINAL)[ctl.C_AW_MODE] == 0.0


def test_option_on_is_inactive_without_saturation():
    """Commands well inside u_max: the freeze factor is exactly 0, the run is the paper's."""
    off = erectctl.simulate("RISE-NN-TAS", 1, t_final=1.5)
    assert np.max(np.abs(off.signals["u1"])) < U_MAX - 10 * WIDTH
    assert np.max(np.abs(off.signals["u2"])) < U_MAX - 10 * WIDTH
    on = erectctl.simulate("RISE-NN-TAS", 1, t_final=1.5, gains=Gains(anti_windup="freeze"))
    for name in ("tracking_error", "sync_error", "u1", "u2"):
        np.testing.assert_array_equal(on.signals[name], off.signals[name], err_msg=name)


#: A nominal limit of 2 V (the plant keeps its 10 V) makes the freeze act in a short run.
LOW_LIMIT = NOMINAL.replace(pump={"u_max": 2.0})


@pytest.mark.parametrize("kind", ["RISE-NN-TAS", "RISE-TAS"])
def test_engines_agree_with_the_option_on(kind):
    gains = Gains(anti_windup="freeze")
    fast = erectctl.simulate(kind, 1, engine="compiled", t_final=3.0, nominal=LOW_LIMIT,
                             gains=gains)
    slow = erectctl.simulate(kind, 1, engine="control", t_final=3.0, nominal=LOW_LIMIT,
                             gains=gains)
    paper = erectctl.simulate(kind, 1, engine="compiled", t_final=3.0, nominal=LOW_LIMIT)
    # the freeze acted: the run differs from the paper's law on the same nominal model
    assert np.max(np.abs(fast.signals["tracking_error"] - paper.signals["tracking_error"])) \
        > 1e-3 * np.max(np.abs(paper.signals["tracking_error"]))
    np.testing.assert_array_equal(fast.t, slow.t)
    for name, metric in (("tracking_error", "tracking"), ("sync_error", "sync")):
        a, b = fast.signals[name], slow.signals[name]
        assert np.max(np.abs(a - b)) < 0.01 * np.max(np.abs(b)), name
        assert getattr(fast, metric).Me == pytest.approx(getattr(slow, metric).Me, rel=0.02)


def test_sampled_loop_runs_the_option():
    """The sampled loop calls the same law: at 1 kHz it stays close to the continuous one."""
    gains = Gains(anti_windup="freeze")
    cont = erectctl.simulate("RISE-TAS", 1, t_final=2.0, nominal=LOW_LIMIT, gains=gains)
    samp = erectctl.simulate("RISE-TAS", 1, t_final=2.0, nominal=LOW_LIMIT, gains=gains,
                             sample_time=1e-4)
    paper = erectctl.simulate("RISE-TAS", 1, t_final=2.0, nominal=LOW_LIMIT, sample_time=1e-4)
    a, b = samp.signals["tracking_error"], cont.signals["tracking_error"]
    gap = np.max(np.abs(a - b))
    assert gap < 0.05 * np.max(np.abs(b))
    assert gap < np.max(np.abs(paper.signals["tracking_error"] - b))


@pytest.mark.parametrize("value, match", [
    ("on", "gains.anti_windup"), (True, "gains.anti_windup"), (None, "gains.anti_windup"),
])
def test_bad_modes_are_refused_naming_the_field(value, match):
    with pytest.raises(ParameterError, match=match):
        Gains(anti_windup=value)


@pytest.mark.parametrize("width", [0.0, -0.1, float("nan"), float("inf"), "0.1"])
def test_bad_widths_are_refused_naming_the_field(width):
    with pytest.raises(ParameterError, match="gains.anti_windup_width"):
        Gains(anti_windup_width=width)


def test_gain_file_carries_the_option(tmp_path):
    text = GainSet().to_toml()
    assert 'anti_windup = "off"' in text and "anti_windup_width = 0.1  # [V]" in text
    g = GainSet.from_toml('[rise]\nanti_windup = "freeze"\nanti_windup_width = 0.2\n')
    assert g.rise.anti_windup == "freeze" and g.rise.anti_windup_width == 0.2
    with pytest.raises(ParameterError, match="gains.anti_windup"):
        GainSet.from_toml('[rise]\nanti_windup = "clamp"\n')


def test_freeze_keeps_the_fast_erection():
    """The measurement behind the option: the paper's law loses case 2 of RISE-NN-TAS at the
    saturated stage change (tests/test_simulation.py); with the freeze the run is ok."""
    res = erectctl.simulate("RISE-NN-TAS", 2, gains=Gains(anti_windup="freeze"))
    assert res.ok, [w.kind for w in res.warnings if w.fatal]
    assert res.tracking.Me < 0.1
    assert res.sync.Me < 1.0


def test_adaptive_allocation_law_runs_the_option():
    """rise_tas_adaptive_law composes the same anti-windup: with it case 2 is kept too."""
    from erectctl.controllers.paper import paper_controller
    ctrl = paper_controller("RISE-NN-TAS", gains=Gains(anti_windup="freeze"),
                            allocation="adaptive")
    res = erectctl.simulate(ctrl, 2)
    assert res.ok and res.tracking.Me < 0.1
