"""The packed parameter vector (erectctl.model.packing) agrees with the dataclasses.

The numba-compiled equations read parameters by the integer constants of
layout.py; a constant that points at the wrong slot silently changes the
physics, so every constant, every field and every packed value is checked.
"""

import dataclasses
import inspect
import re

import numpy as np
import pytest

import erectctl
from erectctl import Parameters
from erectctl.model import packing as layout
from erectctl.model.collision import hysteresis_coefficient

#: Prefix of the module constants for each group.
PREFIX = {"MECH": "mechanism", "LOAD": "load", "CYL": "cylinder", "PUMP": "pump",
          "FLUID": "fluid", "COL": "collision", "TW": "twist", "DIST": "disturbance",
          "FAULT": "faults", "CHG": "charge"}

DEFAULT = Parameters()


def _numeric_fields():
    out = []
    for group in DEFAULT.as_dict():
        for f in dataclasses.fields(getattr(DEFAULT, group)):
            out.append((group, "zeta" if f.name == "law" else f.name))
    return out


def _constants():
    src = inspect.getsource(layout)
    names = re.findall(r"^([A-Z]+)_([A-Za-z0-9_]+)\s*=\s*\d+\s*$", src, flags=re.M)
    return [(prefix, name) for prefix, name in names if prefix in PREFIX]


def test_every_field_appears_exactly_once():
    fields = _numeric_fields()
    assert len(layout.PLANT_FIELDS) == len(set(layout.PLANT_FIELDS)), "duplicate entries"
    assert sorted(layout.PLANT_FIELDS) == sorted(fields)
    assert layout.N_PARAMS == len(fields)
    assert ("collision", "law") not in layout.PLANT_FIELDS
    assert ("collision", "C_r") in layout.PLANT_FIELDS  # kept beside zeta


def test_constants_match_field_indices():
    consts = _constants()
    assert len(consts) == layout.N_PARAMS, "every slot needs exactly one named constant"
    seen = set()
    for prefix, name in consts:
        group = PREFIX[prefix]
        value = getattr(layout, f"{prefix}_{name}")
        assert isinstance(value, int)
        assert value == layout.PLANT_FIELDS.index((group, name)), (prefix, name)
        assert layout.index(group, name) == value
        seen.add(value)
    assert seen == set(range(layout.N_PARAMS))


def test_module_constants_found_by_introspection_too():
    """No constant of the GROUP_name form escapes the regular expression above."""
    found = {f"{p}_{n}" for p, n in _constants()}
    for attr, value in vars(layout).items():
        prefix = attr.split("_", 1)[0]
        if prefix in PREFIX and isinstance(value, int):
            assert attr in found, attr


def _distinct_parameters():
    """A valid parameter set whose values differ from the defaults."""
    return DEFAULT.replace(
        mechanism={"L1": 3.28, "L2": 4.07, "L3": 3.12, "L4": 1.8, "beta0": 2.72,
                   "L5": 6.51, "alpha": 0.61},
        load={"m": 10101.0, "J": 2.62e5, "L8": 4.41, "beta2": -0.151, "g": 9.80665,
              "B": 8.1e4, "A_f": 3501.0, "eps_f": 2.1e-3},
        cylinder={"A1Z": 2.7e-2, "A1F": 6.9e-3, "A2Z": 1.44e-2, "A2F": 4.9e-3,
                  "stroke1": 2.45, "V0Z": 1.1e-4, "V0F": 2.84e-2, "V_line": 1.1e-3,
                  "m_stage": 201.0,
                  "Fc1": 2501.0, "Fc2": 1801.0, "bv1": 8001.0, "bv2": 6001.0, "eps_v": 2.2e-3},
        pump={"D_p": 1.81e-4, "k_w": 301.0, "C_p": 2.57e-11, "u_max": 10.1, "eps_u": 0.051},
        fluid={"beta_e": 7.1e8, "C_t": 4.83e-13, "P_relief": 2.11e7, "G_relief": 1.1e-8,
               "P_charge": 1.01e6, "G_shuttle": 3.1e-11, "P_min": 1.01e5, "G_makeup": 5.1e-8,
               "replenish": 0.99, "eps_p": 1.01e5, "eps_sm": 1.1e-3, "circuit": "ideal",
               "G_charge": 1.2e-9, "P_shift": 1.1e4},
        collision={"K_a": 1.1e9, "K_b": 1.2e9, "n": 1.51, "C_r": 0.61, "v0_min": 0.11,
                   "tau_v0": 2.1e-3, "eps_d": 1.1e-6},
        twist={"l1": 1.31, "l2": 1.11, "l": 2.42, "psi": 0.351, "J1": 2.01e4, "J2": 2.02e4,
               "K_w1": 2.01e7, "K_w2": 3.01e7, "c_w1": 2.51e4, "c_w2": 3.11e4},
        disturbance={"amplitude": 5.01e4, "omega": 1.01},
        faults={"leak1": 1.5, "leak2": 2.5, "pump1": 0.9, "pump2": 0.8},
        charge={"supply": "unlimited", "displacement": 2.8e-5, "speed": 3001.0,
                "relief_ratio": 6.5, "volume": 1.1e-3, "acc_volume": 1e-2,
                "acc_precharge": 7.1e5, "acc_exponent": 1.3},
    )


@pytest.mark.parametrize("params", [DEFAULT, _distinct_parameters()], ids=["default", "distinct"])
def test_pack_puts_each_value_at_its_index(params):
    v = layout.pack(params)
    assert v.dtype == np.float64 and v.shape == (layout.N_PARAMS,)
    assert np.array_equal(v, params.packed())
    for i, (group, name) in enumerate(layout.PLANT_FIELDS):
        grp = getattr(params, group)
        if name == "zeta":
            expected = hysteresis_coefficient(grp.C_r, grp.n, grp.law)
        elif name == "circuit":
            expected = layout.CIRCUIT_CODES[grp.circuit]
        elif name == "supply":
            expected = layout.SUPPLY_CODES[grp.supply]
        else:
            expected = getattr(grp, name)
        assert v[i] == expected, (group, name)


def test_distinct_parameters_really_differ():
    """Guards the previous test: every slot of the distinct set differs from the default."""
    a, b = DEFAULT.packed(), _distinct_parameters().packed()
    assert np.all(a != b), [layout.PLANT_FIELDS[i] for i in np.flatnonzero(a == b)]


@pytest.mark.parametrize("law", ["paper", "exact"])
def test_zeta_slot_follows_the_law(law):
    p = DEFAULT.replace(collision={"C_r": 0.5, "law": law})
    zeta = p.packed()[layout.COL_zeta]
    assert zeta == hysteresis_coefficient(0.5, p.collision.n, law)
    assert zeta > 0.0
    other = "exact" if law == "paper" else "paper"
    assert zeta != DEFAULT.replace(collision={"C_r": 0.5, "law": other}).packed()[layout.COL_zeta]


def test_geometry_slice_is_the_mechanism_vector():
    """dynamics reads geo = p[MECH_L1:MECH_L6 + 1]; it must equal Mechanism.geometry."""
    p = _distinct_parameters()
    v = p.packed()
    assert np.array_equal(v[layout.MECH_L1:layout.MECH_L6 + 1], p.mechanism.geometry)


def test_packed_vector_drives_the_plant():
    """The block accepts a packed vector in place of a Parameters object."""
    from erectctl.model.equilibrium import packed_parameters
    p = _distinct_parameters()
    assert np.array_equal(packed_parameters(p), layout.pack(p))
    assert np.array_equal(packed_parameters(p.packed()), layout.pack(p))
    with pytest.raises(erectctl.ParameterError):
        packed_parameters(np.zeros(layout.N_PARAMS - 1))
