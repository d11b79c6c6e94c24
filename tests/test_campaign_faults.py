"""Faults of a campaign (erectctl.campaign.faults): each maps onto the true plant, the
nominal model or the sensors as documented; the sensor faults become the keyword
arguments of the sampled engine."""

import dataclasses

import pytest

import erectctl
from erectctl import ParameterError, Parameters
from erectctl.campaign import faults as F
from erectctl.campaign.spec import load_spec

TRUE = Parameters()
NOMINAL = erectctl.nominal_parameters(TRUE)


def _faults(table):
    return F.parse_faults("faults", table)


def test_plant_faults_set_the_true_plant_only():
    faults = _faults({"leakage": {"cylinder": [1, 2], "factor": 4.0},
                      "pump": {"cylinder": 2, "displacement": 0.5},
                      "bulk_modulus": {"drop": 0.25}})
    true = F.apply_plant_faults(TRUE, faults)
    assert (true.faults.leak1, true.faults.leak2, true.faults.pump1, true.faults.pump2) == \
        (4.0, 4.0, 1.0, 0.5)
    assert true.fluid.beta_e == pytest.approx(0.75 * TRUE.fluid.beta_e)
    assert F.apply_model_faults(NOMINAL, true, faults) == NOMINAL
    assert erectctl.nominal_parameters(true).faults == erectctl.Faults()
    stuck = F.apply_plant_faults(TRUE, _faults({"pump_stuck": {"cylinder": 1}}))
    assert stuck.faults.pump1 == 0.0 and stuck.faults.pump2 == 1.0
    assert F.apply_plant_faults(TRUE, ()) is TRUE


@pytest.mark.parametrize("fraction", [-0.2, 0.0, 0.1])
def test_com_error_makes_the_allocation_factor_wrong_by_the_fraction(fraction):
    faults = _faults({"com_error": {"fraction": fraction}})
    nominal = F.apply_model_faults(NOMINAL, TRUE, faults)
    assert F.allocation_factor(nominal) == pytest.approx(
        F.allocation_factor(TRUE) * (1 + fraction), rel=1e-12)
    assert nominal.twist.l1 + nominal.twist.l2 == pytest.approx(
        NOMINAL.twist.l1 + NOMINAL.twist.l2, rel=1e-12)
    assert nominal.twist.l == pytest.approx(NOMINAL.twist.l, rel=1e-12)
    assert F.apply_plant_faults(TRUE, faults) is TRUE       # the plant is untouched
    assert dataclasses.replace(nominal, twist=NOMINAL.twist) == NOMINAL


def test_disabled_faults_are_off_and_descriptions():
    faults = _faults({"leakage": {"cylinder": 1, "factor": 3, "enabled": False},
                      "pump_stuck": {"cylinder": 2}})
    assert [f.kind for f in faults] == ["pump_stuck"]
    assert F.describe(faults) == "pump_stuck(cylinder=2)" and F.describe(()) == "none"
    assert faults[0].as_dict() == {"kind": "pump_stuck", "cylinder": [2]}


def test_sensor_settings_are_the_engine_keyword_arguments():
    faults = _faults({"pressure_noise": {"sd": 0.05e6}, "P_Z1_noise": {"sd": 0.1e6},
                      "theta_bias": {"bias": 1e-3}, "theta_resolution": {"step": 1e-4},
                      "displacement_bias": {"bias": -2e-3}, "no_rate_sensor": {}})
    s = F.sensor_settings(faults, 1e-3, 2e-3)
    assert s["sample_time"] == 1e-3 and s["delay"] == 2e-3
    sensors = s["sensors"]
    assert set(sensors) == set(F.SIGNALS)
    assert sensors["theta"] == {"noise_sd": 0.0, "bias": 1e-3, "resolution": 1e-4}
    assert sensors["theta_dot"] is None
    assert sensors["P_Z1"] == {"noise_sd": 0.1e6, "bias": 0.0, "resolution": 0.0}
    for sig in ("P_F1", "P_Z2", "P_F2"):
        assert sensors[sig] == {"noise_sd": 0.05e6, "bias": 0.0, "resolution": 0.0}
    for sig in ("xp1", "xp2"):
        assert sensors[sig] == {"noise_sd": 0.0, "bias": -2e-3, "resolution": 0.0}
    assert F.sensor_settings((), None, None) is None
    ideal = F.sensor_settings((), 5e-4, None)
    assert ideal["delay"] == 0.0 and all(v == {"noise_sd": 0.0, "bias": 0.0, "resolution": 0.0}
                                         for v in ideal["sensors"].values())
    with pytest.raises(ParameterError, match="sampled controller"):
        F.sensor_settings(faults, None, None)


def test_engine_kwargs_build_the_sensors_of_the_engine():
    """The keyword arguments of simulate's sampled engine."""
    from erectctl import Sensor, Sensors
    faults = _faults({"pressure_noise": {"sd": 0.05e6}, "no_rate_sensor": {},
                      "theta_resolution": {"step": 4.8e-5}})
    kw = F.engine_kwargs(F.sensor_settings(faults, 1e-3, None), seed=1234)
    assert set(kw) == {"sample_time", "delay", "sensors"}
    assert kw["sample_time"] == 1e-3 and kw["delay"] == 0.0
    sensors = kw["sensors"]
    assert isinstance(sensors, Sensors)
    assert sensors.seed == 1234 and sensors.theta_dot is None
    assert sensors.theta == Sensor(resolution=4.8e-5) and sensors.xp1 == Sensor()
    assert sensors.P_Z2 == Sensor(noise_sd=0.05e6) and sensors.P_Z1.ideal is False
    assert F.engine_kwargs(None, seed=1) == {}


def test_a_spec_with_sensor_faults_samples_at_1_ms():
    spec = load_spec({"campaign": {"controllers": ["RISE-TAS"], "cases": [1], "samples": 2,
                                   "seed": 1},
                      "faults": {"pressure_noise": {"sd": 0.05e6}}})
    assert spec.sample_time == 1e-3 and spec.sampled
    spec = load_spec({"campaign": {"controllers": ["RISE-TAS"], "cases": [1], "samples": 2,
                                   "seed": 1, "delay": 0.0005}})
    assert spec.sample_time == 1e-3 and spec.delay == 0.0005
    with pytest.raises(ParameterError, match=r"campaign\.delay = 0\.002 s is outside "
                                             r"\[0, campaign\.sample_time = 0\.001\] s"):
        load_spec({"campaign": {"controllers": ["RISE-TAS"], "cases": [1], "samples": 2,
                                "seed": 1, "delay": 0.002}})


def test_every_fault_kind_is_documented():
    text = (erectctl.__file__.rsplit("/", 2)[0] + "/docs/campaigns.md")
    with open(text, encoding="utf-8") as fh:
        doc = fh.read()
    for kind, info in F.FAULT_KINDS.items():
        if info.target == "sensor" and kind != "no_rate_sensor":
            continue
        assert f"`{kind}`" in doc, kind
    for sig in F.SIGNALS + tuple(F.SIGNAL_GROUPS):
        assert f"`{sig}`" in doc, sig
