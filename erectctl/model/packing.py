"""Layout of the packed parameter vector read by the equation functions.

The dataclasses of :mod:`erectctl.model.parameters` are the one source of truth;
:func:`pack` flattens a :class:`~erectctl.model.parameters.Parameters` into a
float64 vector in the order of :data:`PLANT_FIELDS`, and the integer
constants below name the positions for the numba-compiled equations (numba
freezes module-level integers as compile-time constants).
``tests/test_layout.py`` checks that the constants and the field list agree.
"""

import numpy as np

from .collision import hysteresis_coefficient

__all__ = ["PLANT_FIELDS", "N_PARAMS", "pack", "index", "CIRCUIT_CODES", "CIRCUIT_CHARGED",
           "CIRCUIT_IDEAL", "SUPPLY_CODES", "SUPPLY_LIMITED", "SUPPLY_UNLIMITED"]

#: Packed value of fluid.circuit.
CIRCUIT_CHARGED = 0.0
CIRCUIT_IDEAL = 1.0
CIRCUIT_CODES = {"charged": CIRCUIT_CHARGED, "ideal": CIRCUIT_IDEAL}
#: Packed value of charge.supply.
SUPPLY_LIMITED = 0.0
SUPPLY_UNLIMITED = 1.0
SUPPLY_CODES = {"limited": SUPPLY_LIMITED, "unlimited": SUPPLY_UNLIMITED}

#: (group, field) of every entry of the packed vector, in order.
PLANT_FIELDS = (
    ("mechanism", "L1"),
    ("mechanism", "L2"),
    ("mechanism", "L3"),
    ("mechanism", "L4"),
    ("mechanism", "beta0"),
    ("mechanism", "L5"),
    ("mechanism", "alpha"),
    ("mechanism", "L6"),
    ("load", "m"),
    ("load", "J"),
    ("load", "L8"),
    ("load", "beta2"),
    ("load", "g"),
    ("load", "B"),
    ("load", "A_f"),
    ("load", "eps_f"),
    ("cylinder", "A1Z"),
    ("cylinder", "A1F"),
    ("cylinder", "A2Z"),
    ("cylinder", "A2F"),
    ("cylinder", "stroke1"),
    ("cylinder", "stroke2"),
    ("cylinder", "V0Z"),
    ("cylinder", "V0F"),
    ("cylinder", "V_line"),
    ("cylinder", "m_stage"),
    ("cylinder", "Fc1"),
    ("cylinder", "Fc2"),
    ("cylinder", "bv1"),
    ("cylinder", "bv2"),
    ("cylinder", "eps_v"),
    ("pump", "D_p"),
    ("pump", "k_w"),
    ("pump", "C_p"),
    ("pump", "u_max"),
    ("pump", "eps_u"),
    ("fluid", "beta_e"),
    ("fluid", "C_t"),
    ("fluid", "P_relief"),
    ("fluid", "G_relief"),
    ("fluid", "P_charge"),
    ("fluid", "G_shuttle"),
    ("fluid", "P_min"),
    ("fluid", "G_makeup"),
    ("fluid", "replenish"),
    ("fluid", "eps_p"),
    ("fluid", "eps_sm"),
    ("fluid", "G_charge"),
    ("fluid", "P_shift"),
    ("fluid", "circuit"),
    ("collision", "K_a"),
    ("collision", "K_b"),
    ("collision", "n"),
    ("collision", "C_r"),
    ("collision", "zeta"),
    ("collision", "v0_min"),
    ("collision", "tau_v0"),
    ("collision", "eps_d"),
    ("twist", "l1"),
    ("twist", "l2"),
    ("twist", "l"),
    ("twist", "psi"),
    ("twist", "J1"),
    ("twist", "J2"),
    ("twist", "K_w1"),
    ("twist", "K_w2"),
    ("twist", "c_w1"),
    ("twist", "c_w2"),
    ("disturbance", "amplitude"),
    ("disturbance", "omega"),
    ("faults", "leak1"),
    ("faults", "leak2"),
    ("faults", "pump1"),
    ("faults", "pump2"),
    ("charge", "supply"),
    ("charge", "displacement"),
    ("charge", "speed"),
    ("charge", "relief_ratio"),
    ("charge", "volume"),
    ("charge", "acc_volume"),
    ("charge", "acc_precharge"),
    ("charge", "acc_exponent"),
)
N_PARAMS = len(PLANT_FIELDS)

MECH_L1 = 0
MECH_L2 = 1
MECH_L3 = 2
MECH_L4 = 3
MECH_beta0 = 4
MECH_L5 = 5
MECH_alpha = 6
MECH_L6 = 7
LOAD_m = 8
LOAD_J = 9
LOAD_L8 = 10
LOAD_beta2 = 11
LOAD_g = 12
LOAD_B = 13
LOAD_A_f = 14
LOAD_eps_f = 15
CYL_A1Z = 16
CYL_A1F = 17
CYL_A2Z = 18
CYL_A2F = 19
CYL_stroke1 = 20
CYL_stroke2 = 21
CYL_V0Z = 22
CYL_V0F = 23
CYL_V_line = 24
CYL_m_stage = 25
CYL_Fc1 = 26
CYL_Fc2 = 27
CYL_bv1 = 28
CYL_bv2 = 29
CYL_eps_v = 30
PUMP_D_p = 31
PUMP_k_w = 32
PUMP_C_p = 33
PUMP_u_max = 34
PUMP_eps_u = 35
FLUID_beta_e = 36
FLUID_C_t = 37
FLUID_P_relief = 38
FLUID_G_relief = 39
FLUID_P_charge = 40
FLUID_G_shuttle = 41
FLUID_P_min = 42
FLUID_G_makeup = 43
FLUID_replenish = 44
FLUID_eps_p = 45
FLUID_eps_sm = 46
FLUID_G_charge = 47
FLUID_P_shift = 48
FLUID_circuit = 49
COL_K_a = 50
COL_K_b = 51
COL_n = 52
COL_C_r = 53
COL_zeta = 54
COL_v0_min = 55
COL_tau_v0 = 56
COL_eps_d = 57
TW_l1 = 58
TW_l2 = 59
TW_l = 60
TW_psi = 61
TW_J1 = 62
TW_J2 = 63
TW_K_w1 = 64
TW_K_w2 = 65
TW_c_w1 = 66
TW_c_w2 = 67
DIST_amplitude = 68
DIST_omega = 69
FAULT_leak1 = 70
FAULT_leak2 = 71
FAULT_pump1 = 72
FAULT_pump2 = 73
CHG_supply = 74
CHG_displacement = 75
CHG_speed = 76
CHG_relief_ratio = 77
CHG_volume = 78
CHG_acc_volume = 79
CHG_acc_precharge = 80
CHG_acc_exponent = 81


def index(group, name):
    """Position of ``group.name`` in the packed vector."""
    return PLANT_FIELDS.index((group, name))


def pack(params):
    """Flatten ``params`` into the float64 vector of :data:`PLANT_FIELDS`."""
    out = np.empty(N_PARAMS)
    for i, (group, name) in enumerate(PLANT_FIELDS):
        grp = getattr(params, group)
        if name == "zeta":
            out[i] = hysteresis_coefficient(grp.C_r, grp.n, grp.law)
        elif name == "circuit":
            out[i] = CIRCUIT_CODES[grp.circuit]
        elif name == "supply":
            out[i] = SUPPLY_CODES[grp.supply]
        else:
            out[i] = float(getattr(grp, name))
    return out
