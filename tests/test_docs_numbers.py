"""Every number that docs/model.md and docs/frest.md quote in a checked table is the code's.

A table between ``<!-- checked: NAME -->`` and ``<!-- end checked -->`` in
any of :data:`DOCS` is recomputed here cell by cell and must agree to the
digits it prints (half a unit of its last decimal; ``-`` is NaN, a crossover
outside the lines); a checked table that this file does not know, or a known
one missing from the docs, fails too (issue 19, part 5).
"""

import functools
import math
import re

import numpy as np
import pytest

from erectctl import Gains, Parameters
from erectctl import analysis as an
from erectctl.analysis.linear import linear_model
from erectctl.model.kinematics import lever_arm
from erectctl.model.sensors import Sensors
from helpers import REPO, load_module

DOCS = (REPO / "docs" / "model.md", REPO / "docs" / "frest.md")
THETA = math.radians(30.0)
_BLOCK = re.compile(r"<!-- checked: ([\w-]+) -->\n(.*?)<!-- end checked -->", re.S)


def _tables():
    out = {}
    for doc in DOCS:
        for name, body in _BLOCK.findall(doc.read_text(encoding="utf-8")):
            assert name not in out, f"checked table {name} twice"
            lines = [ln.strip() for ln in body.strip().splitlines()
                     if ln.lstrip().startswith("|")]
            out[name] = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]]
    return out


def _agrees(text, value):
    """True if ``value`` prints as ``text`` to the digits ``text`` has ('-': NaN)."""
    if text in ("inf", "-inf"):
        return value == float(text)
    if text == "-":
        return math.isnan(value)
    mantissa, _, exponent = text.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    unit = 10.0 ** (int(exponent or 0) - decimals)
    return abs(float(text) - value) <= 0.5 * unit * (1.0 + 1e-9) + 1e-12 * unit


def _common(m):
    return m["loops"]["common"]


def _check_margins(rows):
    for controller, treatment, pm, gm, disk, wc in rows:
        v = _common(an.margins(THETA, controller, treatment=treatment))
        got = (v["phase_margin_deg"], v["gain_margin"], v["disk_margin"], v["gain_crossover"])
        for text, value in zip((pm, gm, disk, wc), got):
            assert _agrees(text, value), (controller, treatment, text, value)


def _pm_disk(cell):
    pm, disk = (c.strip() for c in cell.split("/"))
    return pm, disk


def _check_sampled(rows):
    for controller, continuous, *sampled in rows:
        v = _common(an.margins(THETA, controller, treatment="at_rest"))
        cases = [(continuous, v)] + [
            (cell, _common(an.discrete_margins(THETA, controller, T, loops=("common",))))
            for cell, T in zip(sampled, (4e-3, 2e-3, 1e-3, 5e-4))]
        for cell, m in cases:
            pm, disk = _pm_disk(cell)
            assert _agrees(pm, m["phase_margin_deg"]), (controller, cell, m["phase_margin_deg"])
            assert _agrees(disk, m["disk_margin"]), (controller, cell, m["disk_margin"])


def _check_rate_filter(rows):
    for controller, rate, *cells in rows:
        T = {"1 kHz": 1e-3, "500 Hz": 2e-3}[rate]
        for cell, f in zip(cells, (0.0, 1e-3, 2e-3, 5e-3, 10e-3)):
            m = _common(an.discrete_margins(THETA, controller, T, delay=T / 2, loops=("common",),
                                            sensors=Sensors(theta_dot=None, rate_filter=f)))
            assert _agrees(cell, m["phase_margin_deg"]), (controller, rate, f, cell,
                                                         m["phase_margin_deg"])


def _hydraulic_mode():
    """The in-motion plant's lightly damped pair near the textbook sqrt(K_h / M_eq)."""
    params = Parameters()
    cyl, fl = params.cylinder, params.fluid
    lin = linear_model(THETA, None, treatment="in_motion")
    tau = float(lever_arm(THETA, params.mechanism.geometry)[0])
    K = sum(fl.beta_e * cyl.A1Z ** 2 / (cyl.V0Z + cyl.V_line + cyl.A1Z * lin.op.x[f"s{k}"]
                                         + cyl.A2Z * (lin.op.y[f"xp{k}"] - lin.op.x[f"s{k}"]))
            for k in (1, 2))
    textbook = math.sqrt(K / (params.load.J / tau ** 2 + 2.0 * cyl.m_stage))
    ev = np.linalg.eigvals(lin.A)
    pair = ev[(np.abs(np.abs(ev) - textbook) < 0.05 * textbook) & (ev.imag > 0)]
    assert pair.size == 1
    return abs(pair[0]), -pair[0].real / abs(pair[0]), textbook


def _pm_ratio(controller):
    pm = {t: _common(an.margins(THETA, controller, treatment=t))["phase_margin_deg"]
          for t in ("at_rest", "in_motion")}
    return pm["at_rest"] / pm["in_motion"]


def _nonsmooth_quantities():
    p, g = Parameters(), Gains()
    ns = linear_model(THETA, None, treatment="in_motion").nonsmooth
    mode, zeta, textbook = _hydraulic_mode()
    return {
        "seal friction at rest, F_c1 / eps_v [N s/m]": p.cylinder.Fc1 / p.cylinder.eps_v,
        "the same over b_v1 [-]": p.cylinder.Fc1 / p.cylinder.eps_v / p.cylinder.bv1,
        "load friction at rest, A_f / eps_f [N m s]": p.load.A_f / p.load.eps_f,
        "the same over B [-]": p.load.A_f / p.load.eps_f / p.load.B,
        "sign term at rest, beta / eps_sign [1/s^3]": g.beta / g.eps_sign,
        "case-1 reference speed at 30 deg [rad/s]": ns.theta_dot,
        "rod speed there [mm/s]": 1e3 * ns.rod_speed,
        "rod speed over eps_v [-]": ns.rod_speed / p.cylinder.eps_v,
        "in-motion hydraulic mode [rad/s]": mode,
        "its damping ratio [-]": zeta,
        "textbook sqrt(K_h / M_eq) [rad/s]": textbook,
        "RISE-NN-TAS common-loop PM, at rest over in motion [-]": _pm_ratio("RISE-NN-TAS"),
        "RISE-TAS common-loop PM, at rest over in motion [-]": _pm_ratio("RISE-TAS"),
        **_passage_quantities(ns),
    }


def _passage_quantities(ns):
    """The charge circuits at the steady passage of 30 deg (the in-motion operating point)."""
    p = Parameters()
    lpm = 6e4
    c = ns.charge
    unlimited = Parameters().replace(charge={"supply": "unlimited"})
    v = _common(an.margins(THETA, "RISE-TAS", unlimited))
    return {
        "charge flow the passage needs, (A_1Z - A_1F) x_p_dot [L/min]":
            lpm * (p.cylinder.A1Z - p.cylinder.A1F) * ns.rod_speed,
        "the charge pump's flow [L/min]": lpm * c["pump"],
        "what the lines take from the charge circuit at the passage [L/min]": lpm * c["lines"],
        "the charge relief's flow there [L/min]": lpm * c["relief"],
        "make-up from tank through the anti-cavitation checks there [L/min]": lpm * c["tank"],
        "rod-side pressure at the passage [MPa]": 1e-6 * c["rod_pressure"],
        "charge pressure at the passage [MPa]": 1e-6 * c["charge_pressure"],
        "pump commands at the passage [V]": float(
            linear_model(THETA, None, treatment="in_motion").op.u.min()),
        "RISE-TAS common-loop PM in motion, unlimited supply [deg]": v["phase_margin_deg"],
        "its disk margin [-]": v["disk_margin"],
    }


def _check_nonsmooth(rows):
    """docs/model.md: the slopes of each treatment and what they make of the loop."""
    values = _nonsmooth_quantities()
    assert [q for q, _v in rows] == list(values)
    for quantity, text in rows:
        assert _agrees(text, values[quantity]), (quantity, text, values[quantity])


@functools.lru_cache(maxsize=None)
def _frest(controller, motion, amplitude):
    return an.estimate_frequency_response(controller, angle=THETA, loop="common",
                                          motion=motion, amplitude=amplitude)


def _check_frest(rows):
    """docs/frest.md: the estimates of the common loop at 30 deg, default lines."""
    for controller, setting, peak, *cells in rows:
        est = _frest(controller, {"hold": False, "motion": True}[setting], float(peak))
        band = (est.frequencies >= 1.0) & (est.frequencies <= 100.0)
        m, lin = est.margins, est.linear_margins
        got = (np.max(np.abs(est.gain_error_db[band])), np.max(np.abs(est.phase_error_deg[band])),
               np.min(est.coherence[band]), m["phase_margin_deg"], m["gain_crossover"],
               m["gain_margin_db"], lin["phase_margin_deg"], lin["gain_crossover"],
               lin["gain_margin_db"], est.rod_speed_peak, est.transient)
        assert len(cells) == len(got)
        for text, value in zip(cells, got):
            assert _agrees(text, float(value)), (controller, setting, peak, text, value)


def _pair(cell):
    return tuple(c.strip() for c in cell.split("/"))


def _check_charge_supply(rows):
    """docs/model.md Section 4: the eight paper runs on the unlimited and limited supplies,
    measured as benchmarks/charge_supply.py measures them."""
    import erectctl
    from erectctl.model import dynamics as dyn
    bench = load_module("benchmarks/charge_supply.py", "bench_charge_supply")
    limited = Parameters()
    supplies = (limited.replace(charge={"supply": "unlimited"}), limited)
    assert len(rows) == 8
    for case, label, tracking, sync, motion, stage, makeup, pressures in rows:
        name = label.split(" ")[0]
        got = {"tracking": [], "sync": [], "motion": [], "stage": []}
        for params in supplies:
            r = erectctl.simulate(name, case=int(case), params=params)
            m, st = bench.peaks(r, params)
            got["tracking"].append(r.tracking.Me)
            got["sync"].append(r.sync.Me)
            got["motion"].append(m)
            got["stage"].append(st)
        for key, cell in (("tracking", tracking), ("sync", sync), ("motion", motion),
                          ("stage", stage)):
            for text, value in zip(_pair(cell), got[key]):
                assert _agrees(text, value), (case, name, key, text, value)
        mk = bench.charge_flows(r, limited, makeup=True).max() * bench.LPM
        X = np.asarray(r.states)
        low = X[:, [dyn.cylinder_offset(k) + j for k in (0, 1) for j in (2, 3)]].min()
        pc = X[:, [dyn.charge_offset(0), dyn.charge_offset(1)]].min()
        assert _agrees(makeup, mk), (case, name, makeup, mk)
        for text, value in zip(_pair(pressures), (low * 1e-6, pc * 1e-6)):
            assert _agrees(text, value), (case, name, "pressures", text, value)


CHECKS = {"margins-30deg": _check_margins, "sampled-30deg": _check_sampled,
          "rate-filter-30deg": _check_rate_filter, "frest-30deg": _check_frest,
          "nonsmooth-30deg": _check_nonsmooth, "charge-supply": _check_charge_supply}


def test_every_checked_table_is_known():
    assert set(_tables()) == set(CHECKS)


#: Tables whose check runs full closed-loop simulations (seven frequency
#: response estimates, two compiled runs each; sixteen whole paper runs).
SLOW = {"frest-30deg", "charge-supply"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
                                  for n in sorted(CHECKS)])
def test_checked_table_agrees_with_the_code(name):
    rows = _tables()[name]
    assert rows
    CHECKS[name](rows)


def test_frest_api_table_shows_the_defaults_of_the_code():
    """docs/frest.md's API table writes signatures with defaults: they must be the code's."""
    import inspect

    from erectctl.analysis import frest

    text = (REPO / "docs" / "frest.md").read_text(encoding="utf-8")
    shown = re.findall(r"^\| `(\w+)\(([^`]*)\)` \|", text, re.M)
    assert {name for name, _args in shown} >= {"estimate_frequency_response",
                                               "default_frequencies"}
    for name, args in shown:
        params = inspect.signature(getattr(frest, name)).parameters
        for key, value in re.findall(r"(\w+)=([^,]+)", args):
            if value.strip() == "...":
                continue
            assert repr(params[key].default) == repr(eval(value)), (name, key, value)


def test_agreement_reads_the_printed_digits():
    assert _agrees("14.05", 14.0549) and not _agrees("14.05", 14.056)
    assert _agrees("7.7e-06", 7.74e-6) and not _agrees("7.7e-06", 7.76e-6)
    assert _agrees("-", math.nan) and not _agrees("-", 0.0)
    assert _agrees("-inf", -math.inf) and _agrees("-5.89", -5.893)
    assert _agrees("156", 155.6) and not _agrees("156", 157.0)
    assert _agrees("inf", math.inf) and not _agrees("inf", 1e9)
