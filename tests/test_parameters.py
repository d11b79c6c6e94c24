"""Parameter specs (erectctl.model.parameters): validation, TOML, replace, describe,
and the physical requirements the default parameter set must meet.

The lists of positive / non-negative / bounded fields below are written out
here from the physics (a mass, area or stiffness must be positive, a friction
or leakage coefficient may be zero, ...), not read from the library's
metadata, so that a field whose bound is lost or wrong fails.
"""

import dataclasses
import math

import numpy as np
import pytest

import erectctl
from erectctl import ParameterError, Parameters
from erectctl._validate import number_text
from erectctl.model import kinematics as kin
from erectctl.model.hydraulics import chamber_volumes
from erectctl.model.parameters import describe

DEFAULT = Parameters()

#: Quantities that must be strictly positive and finite: masses, inertias,
#: lengths, areas, volumes, bulk modulus, stiffnesses, pressures, widths.
POSITIVE = [
    ("mechanism", f) for f in ("L1", "L2", "L3", "L4", "L5", "L6")
] + [
    ("load", f) for f in ("m", "J", "L8", "g", "eps_f")
] + [
    ("cylinder", f) for f in ("A1Z", "A1F", "A2Z", "A2F", "stroke1", "stroke2", "V0Z", "V0F",
                              "m_stage", "eps_v")
] + [
    ("pump", f) for f in ("D_p", "k_w", "u_max", "eps_u")
] + [
    ("fluid", f) for f in ("beta_e", "P_relief", "P_charge", "P_min", "eps_p", "eps_sm")
] + [
    ("collision", f) for f in ("K_a", "K_b", "v0_min", "tau_v0", "eps_d")
] + [
    ("twist", f) for f in ("l1", "l2", "l", "J1", "J2", "K_w1", "K_w2")
] + [
    ("charge", f) for f in ("displacement", "speed", "volume", "acc_precharge")
]

#: Dissipation / leakage / valve / disturbance coefficients: zero allowed.
NONNEGATIVE = [
    ("load", "B"), ("load", "A_f"),
    ("cylinder", "Fc1"), ("cylinder", "Fc2"), ("cylinder", "bv1"), ("cylinder", "bv2"),
    ("cylinder", "V_line"),      # a volume, but "no line modelled" is a valid choice
    ("pump", "C_p"),
    ("fluid", "C_t"), ("fluid", "G_relief"), ("fluid", "G_shuttle"), ("fluid", "G_makeup"),
    ("fluid", "replenish"), ("fluid", "G_charge"), ("fluid", "P_shift"),
    ("twist", "c_w1"), ("twist", "c_w2"),
    ("disturbance", "amplitude"), ("disturbance", "omega"),
    ("faults", "leak1"), ("faults", "leak2"),       # 0 = a leak-free cylinder
    ("charge", "acc_volume"),                       # 0 = no accumulator
]

#: Bounded angles and dimensionless numbers: (group, field, range text, bad values).
BOUNDED = [
    ("mechanism", "beta0", "(0, 3.14159)", [0.0, -0.1, math.pi, 4.0]),
    ("mechanism", "alpha", "(-3.14159, 3.14159)", [-math.pi, math.pi, 4.0]),
    ("load", "beta2", "(-1.5708, 1.5708)", [-math.pi / 2, math.pi / 2, 2.0]),
    ("collision", "n", "[1, 3]", [0.99, 3.01, 0.0]),
    ("collision", "C_r", "(0, 1]", [0.0, -0.2, 1.0 + 1e-9, 2.0]),
    ("twist", "psi", "(0, 1.5708)", [0.0, -0.1, math.pi / 2]),
    ("fluid", "replenish", "[0, 1]", [-0.01, 1.01]),
    ("faults", "pump1", "[0, 1]", [-0.01, 1.01]),   # 0 = a stuck pump
    ("faults", "pump2", "[0, 1]", [-0.01, 1.01]),
    ("charge", "acc_exponent", "[1, 1.66667]", [0.99, 1.7, 0.0]),
    ("charge", "relief_ratio", "(1, inf)", [1.0, 0.5, 0.0, -1.0]),
]

NON_FINITE = [math.nan, math.inf, -math.inf, np.float64(math.nan)]
WRONG_TYPES = ["1.0", "abc", True, False, [1.0], {"v": 1.0}, 1 + 0j, b"1"]


def _with(group, name, value):
    return Parameters(**{group: {name: value}})


def _assert_message(exc, group, name, value_text, *fragments):
    """The message names the field, shows the value (as erectctl._validate writes numbers:
    %g when exact, else the repr) and contains every fragment (the range, the cause)."""
    msg = str(exc.value)
    assert f"{group}.{name}" in msg, msg
    assert value_text in msg, msg
    for frag in fragments:
        assert frag in msg, msg


def test_parameter_error_is_value_error():
    assert issubclass(ParameterError, ValueError)
    assert erectctl.ParameterError is ParameterError


def test_field_lists_cover_every_numeric_field():
    """The lists above classify every numeric field exactly once."""
    listed = set(POSITIVE) | set(NONNEGATIVE) | {(g, f) for g, f, _r, _b in BOUNDED}
    assert len(POSITIVE) + len(NONNEGATIVE) == len(set(POSITIVE) | set(NONNEGATIVE))
    numeric = [(g, f.name) for g in DEFAULT.as_dict()
               for f in dataclasses.fields(getattr(DEFAULT, g))
               if f.name not in ("law", "circuit", "supply")]
    assert sorted(listed) == sorted(numeric)


@pytest.mark.parametrize("group,name", POSITIVE)
def test_positive_fields_reject_nonpositive_and_nonfinite(group, name):
    for value in [0, 0.0, -1, -1.0, -1e-300] + NON_FINITE:
        with pytest.raises(ParameterError) as exc:
            _with(group, name, value)
        _assert_message(exc, group, name, number_text(float(value)), "(0, inf)")


@pytest.mark.parametrize("group,name", POSITIVE + NONNEGATIVE)
def test_numeric_fields_reject_wrong_types(group, name):
    bad = list(WRONG_TYPES)
    if (group, name) not in (("mechanism", "L6"), ("cylinder", "stroke2"), ("fluid", "G_shuttle"),
                             ("fluid", "replenish"), ("fluid", "G_charge"), ("fluid", "P_shift")):
        bad.append(None)  # None only means "derive it" (or "the circuit's preset")
    for value in bad:
        with pytest.raises(ParameterError) as exc:
            _with(group, name, value)
        _assert_message(exc, group, name, repr(value), "type", "real number")


@pytest.mark.parametrize("group,name", NONNEGATIVE)
def test_nonnegative_fields_accept_zero_reject_negative(group, name):
    p = _with(group, name, 0.0)
    assert getattr(getattr(p, group), name) == 0.0
    for value in [-1.0, -1e-12] + NON_FINITE:
        with pytest.raises(ParameterError) as exc:
            _with(group, name, value)
        _assert_message(exc, group, name, number_text(float(value)), "[0, ")


@pytest.mark.parametrize("group,name,rng,bad", BOUNDED)
def test_bounded_fields(group, name, rng, bad):
    for value in bad + [math.nan, math.inf]:
        with pytest.raises(ParameterError) as exc:
            _with(group, name, value)
        _assert_message(exc, group, name, number_text(float(value)), rng)


def test_ints_and_numpy_scalars_are_accepted_as_floats():
    p = Parameters(load={"m": 12000, "J": np.float32(3e5)}, twist={"l1": np.float64(1.25),
                                                                   "l2": 1.15})
    assert p.load.m == 12000.0 and isinstance(p.load.m, float)
    assert isinstance(p.load.J, float)


def test_restitution_one_is_allowed():
    """C_r = 1 (closed bound) is the elastic contact used by the energy test."""
    p = _with("collision", "C_r", 1.0)
    from erectctl.model.packing import index
    assert p.packed()[index("collision", "zeta")] == 0.0


@pytest.mark.parametrize("law", ["Paper", "hertz", "", 1.0, None])
def test_unknown_collision_law(law):
    with pytest.raises(ParameterError) as exc:
        _with("collision", "law", law)
    _assert_message(exc, "collision", "law", repr(law), "paper", "exact")


@pytest.mark.parametrize("changes", [
    {"L2": 100.0}, {"L2": 0.2}, {"L1": 20.0}, {"L3": 0.05},
])
def test_geometry_that_does_not_close(changes):
    with pytest.raises(ParameterError) as exc:
        Parameters(mechanism=changes)
    msg = str(exc.value)
    assert "does not close" in msg
    (name, value), = changes.items()
    assert f"{name}={value}" in msg, msg


def test_inconsistent_initial_cylinder_length():
    with pytest.raises(ParameterError) as exc:
        Parameters(mechanism={"L6": DEFAULT.mechanism.L6 + 0.01})
    _assert_message(exc, "mechanism", "L6", repr(DEFAULT.mechanism.L6 + 0.01), "x_p(0) = 0")


@pytest.mark.parametrize("l1,l2,l", [(1.3, 1.1, 3.0), (1.3, 1.1, 2.3), (1.0, 1.0, 2.1)])
def test_lever_lengths_must_add_up(l1, l2, l):
    with pytest.raises(ParameterError) as exc:
        Parameters(twist={"l1": l1, "l2": l2, "l": l})
    _assert_message(exc, "twist", "l", repr(float(l)), "l1 + l2")


@pytest.mark.parametrize("changes,field", [
    ({"load": {"m": 20000.0}}, "load.J"),               # J < m L8^2
    ({"cylinder": {"A2Z": 0.03}}, "cylinder.A2Z"),       # second stage bigger
    ({"cylinder": {"A1F": 0.03}}, "cylinder.A1F"),       # annulus bigger than piston
    ({"fluid": {"P_charge": 30e6}}, "fluid.P_charge"),   # charge above relief
    ({"cylinder": {"V0F": 0.02}}, "cylinder.V0F"),       # rod chamber too small
    ({"cylinder": {"stroke1": 5.0}}, "cylinder.stroke1"),  # longer than the whole stroke
    ({"cylinder": {"stroke1": 0.5}}, "cylinder.stroke1"),  # stage change far too early
])
def test_cross_field_checks(changes, field):
    with pytest.raises(ParameterError) as exc:
        Parameters(**changes)
    assert field in str(exc.value)


def test_unknown_keys():
    with pytest.raises(ParameterError, match=r"load\.mass"):
        Parameters(load={"mass": 1.0})
    with pytest.raises(ParameterError, match="lod"):
        Parameters.from_dict({"lod": {"m": 1.0}})
    with pytest.raises(ParameterError, match="loads"):
        DEFAULT.replace(loads={"m": 1.0})
    with pytest.raises(ParameterError, match=r"load\.mass"):
        DEFAULT.replace(load={"mass": 1.0})
    with pytest.raises(TypeError):
        Parameters(lod={"m": 1.0})  # not a dataclass field at all


@pytest.mark.parametrize("value", [5, "heavy", [1.0], erectctl.Twist()])
def test_group_of_wrong_type(value):
    with pytest.raises(ParameterError, match="load must be a table"):
        Parameters(load=value)
    with pytest.raises(ParameterError, match="load must be a table"):
        Parameters.from_dict({"load": value})


def test_from_dict_needs_a_table():
    with pytest.raises(ParameterError):
        Parameters.from_dict([("load", {})])


# -- TOML --------------------------------------------------------------------

MODIFIED = dict(
    load={"m": 12345.678901234567, "beta2": -0.1234567890123},
    mechanism={"L5": 6.55},
    cylinder={"stroke1": 2.3, "Fc1": 0.0},
    collision={"C_r": 0.3, "law": "exact"},
    fluid={"circuit": "ideal", "replenish": 0.5},
    twist={"l1": 1.2000000000000002, "l2": 1.2, "l": 2.4000000000000004},
)


@pytest.mark.parametrize("params", [DEFAULT, DEFAULT.replace(**MODIFIED)],
                         ids=["default", "modified"])
def test_toml_round_trip_is_exact(params, tmp_path):
    text = params.to_toml()
    back = Parameters.from_toml(text)
    assert back == params
    assert np.array_equal(back.packed(), params.packed())
    path = tmp_path / "params.toml"
    assert params.to_toml(path) == text
    assert Parameters.from_toml(path) == params
    assert Parameters.from_toml(str(path)) == params


def test_toml_partial_file_takes_defaults(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[load]\nm = 9000.0\n")
    p = Parameters.from_toml(path)
    assert p.load.m == 9000.0
    assert p.replace(load={"m": DEFAULT.load.m}) == DEFAULT


@pytest.mark.parametrize("text,needle", [
    ("[load\nm = 1.0\n", "malformed TOML"),
    ("[load]\nm = = 1.0\n", "malformed TOML"),
    ("[load]\nm = 1.0\nm = 2.0\n", "malformed TOML"),
    ("[load]\nmass = 1.0\n", "load.mass"),
    ("[loads]\nm = 1.0\n", "loads"),
    ('[load]\nm = "heavy"\n', "load.m"),
    ("[load]\nm = -5.0\n", "load.m"),
    ("[load]\nm = nan\n", "load.m"),
    ("load = 5\n", "load"),
    ('[collision]\nlaw = "elastic"\n', "collision.law"),
])
def test_bad_toml(text, needle):
    with pytest.raises(ParameterError) as exc:
        Parameters.from_toml(text)
    assert needle in str(exc.value)


def test_toml_path_object_with_equals_sign(tmp_path):
    path = tmp_path / "run=1" / "params.toml"
    path.parent.mkdir()
    DEFAULT.to_toml(path)
    assert Parameters.from_toml(path) == DEFAULT


def test_toml_str_path_with_equals_sign(tmp_path):
    path = tmp_path / "run=1" / "params.toml"
    path.parent.mkdir()
    DEFAULT.to_toml(path)
    assert Parameters.from_toml(str(path)) == DEFAULT


def test_missing_toml_file(tmp_path):
    with pytest.raises(ParameterError, match="cannot read"):
        Parameters.from_toml(tmp_path / "nope.toml")


@pytest.mark.parametrize("content, needle", [
    (b"\x89PNG\r\n\x1a\n\x00", "not UTF-8 text"),
    (("a = " + "[" * 3000 + "]" * 3000).encode(), "nested too deeply"),
    (b"#" * ((1 << 20) + 1), "larger than"),
    (b"[load]\nm = 1" + b"0" * 400 + b"\n", "load.m"),
])
def test_hostile_toml_files(tmp_path, content, needle):
    path = tmp_path / "p.toml"
    path.write_bytes(content)
    with pytest.raises(ParameterError, match=needle):
        Parameters.from_toml(path)


def test_to_toml_replaces_the_file_atomically(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("old")
    DEFAULT.to_toml(path)
    assert Parameters.from_toml(path) == DEFAULT
    (tmp_path / "d.toml").mkdir()
    with pytest.raises(IsADirectoryError):
        DEFAULT.to_toml(tmp_path / "d.toml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.toml", "p.toml"]


# -- replace -------------------------------------------------------------------

def test_replace_changes_only_what_is_asked():
    q = DEFAULT.replace(load={"m": 12000.0})
    assert q.load.m == 12000.0 and DEFAULT.load.m == 10000.0
    assert dataclasses.replace(q.load, m=DEFAULT.load.m) == DEFAULT.load
    for name in ("mechanism", "cylinder", "pump", "fluid", "collision", "twist", "disturbance"):
        assert getattr(q, name) == getattr(DEFAULT, name)
    assert q.packed()[erectctl.model.packing.index("load", "m")] == 12000.0


def test_replace_rederives_L6():
    q = DEFAULT.replace(mechanism={"L5": 6.6})
    geo = q.mechanism.geometry
    assert q.mechanism.L6 == pytest.approx(kin.cylinder_length(0.0, geo), abs=1e-12)
    assert q.mechanism.L6 != DEFAULT.mechanism.L6
    assert kin.cylinder_extension(0.0, geo) == pytest.approx(0.0, abs=1e-12)


def test_replace_rederives_stroke2_from_stroke1():
    q = DEFAULT.replace(cylinder={"stroke1": 2.3})
    full = kin.cylinder_extension(math.pi / 2, q.mechanism.geometry)
    assert q.cylinder.stroke1 + q.cylinder.stroke2 == pytest.approx(full, abs=1e-12)


def test_replace_keeps_an_explicit_stroke2():
    q = DEFAULT.replace(cylinder={"stroke2": 1.9})
    assert q.cylinder.stroke2 == 1.9


def test_replace_geometry_rederives_stroke2():
    q = DEFAULT.replace(mechanism={"L5": 6.6})
    full = kin.cylinder_extension(math.pi / 2, q.mechanism.geometry)
    assert q.cylinder.stroke1 + q.cylinder.stroke2 == pytest.approx(full, abs=1e-9)
    # what building the same parameters from scratch gives
    assert q == Parameters(mechanism={"L5": 6.6})


def test_parameters_are_immutable():
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT.load.m = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT.load = None
    v = DEFAULT.packed()
    v[:] = 0.0
    assert DEFAULT.packed()[erectctl.model.packing.index("load", "m")] == 10000.0


# -- describe -------------------------------------------------------------------

def test_describe_lists_every_field_with_unit():
    rows = describe()
    keys = [(g, f) for g, f, *_ in rows]
    expected = [(g, f.name) for g in DEFAULT.as_dict()
                for f in dataclasses.fields(getattr(DEFAULT, g))]
    assert keys == expected
    for group, name, value, unit, meaning, rng in rows:
        assert value == getattr(getattr(DEFAULT, group), name)
        assert isinstance(unit, str) and unit.strip(), (group, name)
        assert isinstance(meaning, str) and len(meaning) > 5, (group, name)
        assert rng.startswith(("(", "[", "{")), (group, name, rng)
    units = {(g, f): u for g, f, _v, u, *_ in rows}
    # spot checks of the units (SI)
    assert units["load", "m"] == "kg"
    assert units["load", "J"] == "kg m^2"
    assert units["fluid", "beta_e"] == "Pa"
    assert units["cylinder", "A1Z"] == "m^2"
    assert units["cylinder", "V0Z"] == "m^3"
    assert units["pump", "k_w"] == "rpm/V"
    assert units["mechanism", "alpha"] == "rad"


def test_describe_reflects_given_parameters():
    q = DEFAULT.replace(load={"m": 11111.0})
    rows = {(g, f): v for g, f, v, *_ in describe(q)}
    assert rows["load", "m"] == 11111.0


# -- physical requirements on the default set -------------------------------------

def _stage_sequenced(xp, cyl):
    """First stage moves first, then the second (the ideal sequencing)."""
    s = np.minimum(xp, cyl.stroke1)
    return s, xp - s


def test_table1_values():
    """Table 1 of the paper, as reconstructed in the reading note."""
    p = DEFAULT
    assert (p.load.m, p.load.J, p.load.B, p.load.A_f) == (1e4, 2.61e5, 8e4, 3500.0)
    assert (p.pump.k_w, p.pump.D_p, p.pump.C_p) == (300.0, 1.8e-4, 2.56e-11)
    c = p.cylinder
    assert (c.A1Z, c.A1F, c.A2Z, c.A2F) == (2.69e-2, 6.8e-3, 1.43e-2, 4.8e-3)
    assert (c.stroke1, c.V0Z, c.V0F) == (2.442, 1.075e-4, 2.83e-2)
    assert (p.fluid.C_t, p.fluid.beta_e) == (4.82e-13, 7e8)
    assert (p.disturbance.amplitude, p.disturbance.omega) == (5e4, 1.0)


def test_stage_change_falls_mid_erection():
    geo = DEFAULT.mechanism.geometry
    theta_s = kin.theta_from_extension(DEFAULT.cylinder.stroke1, geo, math.radians(45))
    assert kin.cylinder_extension(theta_s, geo) == pytest.approx(DEFAULT.cylinder.stroke1,
                                                                  abs=1e-10)
    assert 35.0 < math.degrees(theta_s) < 65.0


def test_full_stroke_ends_at_ninety_degrees():
    geo = DEFAULT.mechanism.geometry
    cyl = DEFAULT.cylinder
    assert cyl.stroke1 + cyl.stroke2 == pytest.approx(kin.cylinder_extension(math.pi / 2, geo),
                                                      abs=1e-12)
    assert cyl.stroke2 > 0


def test_full_stroke_fits_the_chambers():
    """V_F (and V_Z) stay positive from retracted to the end of the second stage."""
    cyl = DEFAULT.cylinder
    xp = np.linspace(0.0, cyl.stroke1 + cyl.stroke2, 2001)
    s, q = _stage_sequenced(xp, cyl)
    # Table 1's chambers alone (no pump-line volume) already hold the full stroke
    VZ, VF = chamber_volumes(s, q, cyl.A1Z, cyl.A1F, cyl.A2Z, cyl.A2F, cyl.V0Z, cyl.V0F)
    assert np.all(VF > 0.0) and np.all(VZ > 0.0)
    assert VF[-1] == pytest.approx(cyl.V0F - cyl.A1F * cyl.stroke1 - cyl.A2F * cyl.stroke2)
    assert VF[-1] > 0.05 * cyl.V0F
    # and still positive with the stops compressed by a few mm at the end
    VZ, VF = chamber_volumes(cyl.stroke1 + 5e-3, cyl.stroke2 + 5e-3, cyl.A1Z, cyl.A1F,
                             cyl.A2Z, cyl.A2F, cyl.V0Z, cyl.V0F)
    assert VF > 0.0


def _required_pressures(p, theta, extra_moment=0.0, extra_force=(0.0, 0.0)):
    """Piston pressure of each cylinder that holds the load at theta.

    The thrust is shared so that F1 l1 = F2 l2 (no twist), the active stage's
    areas are used, and the rod side is at the charge pressure.
    """
    geo = p.mechanism.geometry
    cyl = p.cylinder
    xp = kin.cylinder_extension(theta, geo)
    tau = kin.lever_arm(theta, geo)[0]
    M = p.load.m * p.load.g * p.load.L8 * math.cos(p.load.beta2 + theta) + extra_moment
    F = M / tau
    l1, l2, l = p.twist.l1, p.twist.l2, p.twist.l
    F1, F2 = F * l2 / l + extra_force[0], F * l1 / l + extra_force[1]
    AZ, AF = (cyl.A1Z, cyl.A1F) if xp < cyl.stroke1 else (cyl.A2Z, cyl.A2F)
    Pc = p.fluid.P_charge
    return (F1 + AF * Pc) / AZ, (F2 + AF * Pc) / AZ


def test_cylinders_hold_the_load_within_relief_pressure():
    thetas = np.radians(np.arange(0.0, 90.5, 1.0))
    P = np.array([_required_pressures(DEFAULT, t) for t in thetas])
    assert np.all(P > DEFAULT.fluid.P_charge)          # gravity always loads the piston side
    assert np.all(P < DEFAULT.fluid.P_relief), P.max()
    # F1 l1 = F2 l2 with l1 > l2: cylinder 2 works harder
    assert np.all(P[:, 1] > P[:, 0])


def test_cylinders_erect_against_friction_and_disturbance_within_relief():
    """Worst case of the paper's fast case: gravity + peak viscous friction + Coulomb
    + the full disturbance + seal friction, still below the relief pressure."""
    p = DEFAULT
    extra = (p.load.B * 0.133 + p.load.A_f + p.disturbance.amplitude)
    thetas = np.radians(np.arange(0.0, 90.5, 1.0))
    P = np.array([_required_pressures(p, t, extra, (p.cylinder.Fc1 + p.cylinder.bv1 * 0.4,
                                                    p.cylinder.Fc2 + p.cylinder.bv2 * 0.4))
                  for t in thetas])
    assert np.all(P < p.fluid.P_relief), P.max()


def test_pressure_requirement_jumps_up_at_the_stage_change():
    """The second stage has the smaller area, so the hold pressure jumps up."""
    geo = DEFAULT.mechanism.geometry
    ts = kin.theta_from_extension(DEFAULT.cylinder.stroke1, geo, 0.8)
    before = np.array(_required_pressures(DEFAULT, ts - 1e-6))
    after = np.array(_required_pressures(DEFAULT, ts + 1e-6))
    assert np.all(after > 1.5 * before)


def test_cylinders_are_off_centre():
    """l1 != l2, so equal thrusts F twist the load by F (l2 - l1) != 0."""
    tw = DEFAULT.twist
    assert tw.l1 + tw.l2 == pytest.approx(tw.l)
    F = 1e5
    assert abs(F * (tw.l2 - tw.l1)) > 1e3
