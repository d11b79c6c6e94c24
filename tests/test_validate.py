"""Tests of erectctl._validate and of the argument checks of the public entry points."""

import math

import numpy as np
import pytest

import erectctl
from erectctl import _validate as v
from erectctl.analysis import linearize
from erectctl.controllers.trajectory import TrajectorySpec
from erectctl.errors import ParameterError
from erectctl.simulation import T_FINAL_MAX, simulate_open_loop


@pytest.mark.parametrize("value, ok", [
    (1, 1.0), (2.5, 2.5), (np.float32(0.5), 0.5), (np.int64(3), 3.0),
])
def test_check_real_accepts_real_numbers(value, ok):
    assert v.check_real("x", value, lo=0.0, hi=10.0) == ok


@pytest.mark.parametrize("value, match", [
    (True, "type bool"), ("1", "type str"), (None, "type NoneType"), (1j, "type complex"),
    ([1.0], "type list"), (math.nan, "not a finite number"), (math.inf, "not a finite"),
    (10**400, "not a finite"), (-1.0, r"x = -1 m is outside \[0, 10\] m"),
    (11.0, "outside"),
])
def test_check_real_names_the_argument_and_the_bound(value, match):
    with pytest.raises(ParameterError, match=match) as info:
        v.check_real("x", value, lo=0.0, hi=10.0, unit="m")
    assert str(info.value).startswith("x = ")


def test_open_bounds_and_durations():
    with pytest.raises(ParameterError, match=r"outside \(0, 5\] s"):
        v.check_duration("t", 0.0, 5.0)
    assert v.check_duration("t", 5.0, 5.0) == 5.0
    with pytest.raises(ParameterError, match=r"\[0.1, 1\] s"):
        v.check_step("dt", 0.05, 0.1, 1.0)


def test_integers_bools_choices_strings():
    assert v.check_int("n", 3.0, 2, 5) == 3
    for bad in (2.5, True, "3", math.inf, 1j, 10**400):
        with pytest.raises(ParameterError, match="n = "):
            v.check_int("n", bad, 2, 5)
    with pytest.raises(ParameterError, match=r"outside \[2, 5\]"):
        v.check_int("n", 6, 2, 5)
    assert v.check_bool("b", np.bool_(True)) is True
    with pytest.raises(ParameterError, match="True or False"):
        v.check_bool("b", 1)
    assert v.check_choice("c", "a", ("a", "b")) == "a"
    with pytest.raises(ParameterError, match=r"not one of \['a', 'b'\]"):
        v.check_choice("c", "z", ("a", "b"))
    assert v.check_str("s", None, allow_none=True) is None
    with pytest.raises(ParameterError, match="expected a string"):
        v.check_str("s", 3)


# -- the calls --------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    (dict(t_final=-1), r"t_final = -1 s is outside \(0, 600\] s"),
    (dict(t_final=math.nan), "t_final = nan is not a finite number"),
    (dict(t_final=math.inf), "t_final = inf is not a finite number"),
    (dict(t_final=1e9), r"t_final = 1e\+09 s is outside \(0, 600\] s"),
    (dict(dt=0), r"dt = 0 s is outside \[1e-05, 1\] s"),
    (dict(t_final=600.0, dt=1e-5), "at most 1000000"),
    (dict(params={"load": {"m": 1.0}}), "Parameters.from_dict"),
    (dict(params="plant.toml"), "Parameters.from_toml"),
    (dict(nominal=3), "nominal = 3 has type int"),
    (dict(case=True), "case = True"),
    (dict(case=3), r"case = 3 is outside \[1, 2\]"),
    (dict(engine="fast"), "engine = 'fast'"),
    (dict(rtol=1.0), "rtol = 1 is outside"),
    (dict(disturbance="yes"), "disturbance = 'yes'"),
    (dict(gains=erectctl.PIDGains()), "needs erectctl.Gains"),
    (dict(engine="control", solver="euler"), "solver = 'euler'"),
])
def test_simulate_refuses_bad_arguments_before_any_work(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        erectctl.simulate("RISE-TAS", **kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(t_final=1e7), r"t_final = 1e\+07 s is outside \(0, 600\] s"),
    (dict(t_final=0.0), "t_final = 0 s"),
    (dict(u1=math.nan), "u1 = nan"),
    (dict(u2=1e308), r"u2 = 1e\+308 V is outside \[-1000, 1000\] V"),
    (dict(n_points=1), r"n_points = 1 is outside \[2, 1000000\]"),
    (dict(n_points=10.5), "n_points = 10.5 is not an integer"),
    (dict(params={}), "Parameters.from_dict"),
    (dict(disturbance=None), "disturbance = None"),
])
def test_simulate_open_loop_refuses_bad_arguments(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        simulate_open_loop(**kwargs)


@pytest.mark.parametrize("theta0, match", [
    (math.nan, "theta0 = nan"), ("0.5", "theta0 = '0.5' has type str"),
])
def test_linearize_refuses_bad_arguments(theta0, match):
    with pytest.raises(ParameterError, match=match):
        linearize(theta0)
    with pytest.raises(ParameterError, match="params = "):
        linearize(0.5, params={"load": {}})
    with pytest.raises(ParameterError, match="unknown controller"):
        linearize(0.5, controller="LQR")


def test_the_bound_is_the_documented_one():
    assert T_FINAL_MAX == 600.0
    assert "T_FINAL_MAX" in erectctl.simulate.__doc__


# -- one validator family: every dataclass field is checked by _validate.check_field --------

@pytest.mark.parametrize("build, expected", [
    (lambda: erectctl.Parameters(load={"m": -1.0}),
     "load.m = -1 kg is outside (0, inf) kg (mass of the erection load (Table 1))"),
    (lambda: erectctl.Gains(k1=-2.5), "gains.k1 = -2.5 1/s is outside (0, inf) 1/s"),
    (lambda: erectctl.PIDGains(kP=-1.0), "pid.kP = -1 V/rad is outside [0, inf) V/rad"),
    (lambda: erectctl.Sensor(noise_sd=-0.1), "sensor.noise_sd = -0.1 signal unit is outside"),
    (lambda: erectctl.Sensors(rate_filter=-1e-3),
     "sensors.rate_filter = -0.001 s is outside [0, inf) s"),
    (lambda: erectctl.AllocationAdaptation(gamma=-1.0),
     "allocation.gamma = -1 1/(m s) is outside [0, inf) 1/(m s)"),
    (lambda: TrajectorySpec(omega_max=-1.0),
     "trajectory.omega_max = -1 rad/s is outside (0, inf) rad/s"),
])
def test_every_field_family_writes_one_message_style(build, expected):
    """Parameters, gains, sensors, the adaptive allocation and the trajectory spec all
    say '<group>.<field> = <value> <unit> is outside <interval> <unit>' (the meaning in
    parentheses where the field has one): the field, the value as given and the bound."""
    with pytest.raises(ParameterError) as info:
        build()
    assert str(info.value).startswith(expected), str(info.value)


def test_a_value_just_outside_a_bound_is_shown_exactly():
    """%g would print 1 for 1 + 1e-9 and make the message contradict itself."""
    with pytest.raises(ParameterError, match=r"C_r = 1\.000000001 is outside \(0, 1\]"):
        erectctl.Parameters(collision={"C_r": 1.0 + 1e-9})


def test_huge_integers_are_named_by_their_size():
    with pytest.raises(ParameterError, match=r"x = ~1e5000 \(an integer\) is not a finite"):
        v.check_real("x", 10**5000, lo=0.0, hi=1.0)
    with pytest.raises(ParameterError, match=r"n = ~-1e400 \(an integer\) is outside \[2, 5\]"):
        v.check_int("n", -10**400, 2, 5)
