"""The state-space realisations the analysis layer returns are ones python-control evaluates
accurately.

In SI units the loop's matrix A spans about twenty decades (pressures of 1e7 Pa
beside positions of 1e-4 m).  Where slycot is installed, python-control
evaluates frequency responses by TB05AD without balancing, which on that
realisation errs by percent; the returned systems therefore have their states
divided by their typical magnitudes (the transfer function is unchanged), and
the SI realisation stays available with ``si_states=True``.
"""

import math

import control
import numpy as np
import pytest

import erectctl.analysis as an
from erectctl.analysis.operating import scaled_state_labels
from helpers import dense_response

THETA = math.radians(30.0)
W = np.array([1e-2, 1.0, 30.0, 300.0, 1e3])


def _rel(H, ref):
    return float(np.max(np.abs(H - ref) / np.abs(ref)))


def _python_control(sys, w):
    return np.moveaxis(sys.frequency_response(w).complex, -1, 0)


@pytest.fixture(scope="module")
def loops():
    return {"continuous": (an.linearize(THETA, "RISE-TAS"),
                           an.linearize(THETA, "RISE-TAS", si_states=True)),
            "sampled": (an.sampled_loop(THETA, "RISE-TAS", 1e-3, delay=0.5e-3),
                        an.sampled_loop(THETA, "RISE-TAS", 1e-3, delay=0.5e-3, si_states=True))}


@pytest.mark.parametrize("kind", ["continuous", "sampled"])
def test_scaled_and_si_realisations_have_one_transfer_function(loops, kind):
    scaled, si = loops[kind]
    assert _rel(dense_response(scaled, W), dense_response(si, W)) < 1e-9
    assert scaled.nstates == si.nstates
    assert scaled.input_labels == si.input_labels and scaled.output_labels == si.output_labels


@pytest.mark.parametrize("kind", ["continuous", "sampled"])
def test_python_control_evaluates_the_returned_loop_exactly(loops, kind):
    # TB05AD's rounding next to the loop's integrator (at 0.01 rad/s) is 6e-6 of the gain
    # on the continuous loop; elsewhere it is below 1e-9
    scaled, _si = loops[kind]
    assert _rel(_python_control(scaled, W), dense_response(scaled, W)) < 1e-5


def test_the_parts_in_series_are_the_loop_through_python_control():
    parts = an.linearize_parts(THETA, "RISE-TAS")
    series = control.series(parts.plant, parts.controller)
    ref = dense_response(an.linearize(THETA, "RISE-TAS", si_states=True), W)
    assert _rel(_python_control(series, W), ref) < 1e-5


def test_the_si_realisation_is_what_slycot_gets_wrong(loops):
    """Why the states are scaled, with the figures the docstrings quote: where
    python-control uses slycot's TB05AD, the SI realisation's gain on 1-1000 rad/s
    (31 points) is up to 8 % off on the RISE-TAS loop at 30 deg, and off by a factor
    of up to 6.9 on that loop sampled at 1 kHz with the delay T/2."""
    pytest.importorskip("slycot")
    w = np.logspace(0.0, 3.0, 31)
    for kind, lo, hi in (("continuous", 0.04, 0.16), ("sampled", 3.0, 12.0)):
        si = loops[kind][1]
        ratio = np.abs(_python_control(si, w)[:, 0, 0]) / np.abs(dense_response(si, w)[:, 0, 0])
        worst = max(ratio.max(), 1.0 / ratio.min()) - 1.0
        assert lo < worst < hi, (kind, worst)


def test_scaled_state_labels_name_the_scale():
    assert scaled_state_labels(["P_Z1", "x_p1", "theta", "I"], [1e7, 1e-3, 1e-4, 1.0]) == [
        "P_Z1/1e7", "x_p1/1e-3", "theta/1e-4", "I"]
    assert scaled_state_labels(["a"], [0.35]) == ["a/0.35"]
    scaled, si = an.linearize(THETA, "RISE-TAS"), an.linearize(THETA, "RISE-TAS", si_states=True)
    assert [s.split("/")[0] for s in scaled.state_labels] == si.state_labels
