"""Every margin that docs/model.md quotes in a checked table is what the code computes.

A table between ``<!-- checked: NAME -->`` and ``<!-- end checked -->`` is
recomputed here cell by cell and must agree to the digits it prints (half a
unit of its last decimal); a checked table that this file does not know, or
a known one missing from the docs, fails too (issue 19, part 5).
"""

import math
import re

import pytest

from erectctl import analysis as an
from erectctl.model.sensors import Sensors
from helpers import REPO

DOC = REPO / "docs" / "model.md"
THETA = math.radians(30.0)
_BLOCK = re.compile(r"<!-- checked: ([\w-]+) -->\n(.*?)<!-- end checked -->", re.S)


def _tables():
    out = {}
    for name, body in _BLOCK.findall(DOC.read_text(encoding="utf-8")):
        lines = [ln for ln in body.strip().splitlines() if ln.startswith("|")]
        out[name] = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]]
    return out


def _agrees(text, value):
    """True if ``value`` prints as ``text`` to the digits ``text`` has."""
    if text == "inf":
        return value == math.inf
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(float(text) - value) <= 0.5 * 10.0 ** -decimals * (1.0 + 1e-9) + 1e-12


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


CHECKS = {"margins-30deg": _check_margins, "sampled-30deg": _check_sampled,
          "rate-filter-30deg": _check_rate_filter}


def test_every_checked_table_is_known():
    assert set(_tables()) == set(CHECKS)


@pytest.mark.parametrize("name", sorted(CHECKS))
def test_checked_table_agrees_with_the_code(name):
    rows = _tables()[name]
    assert rows
    CHECKS[name](rows)


def test_agreement_reads_the_printed_digits():
    assert _agrees("14.05", 14.0549) and not _agrees("14.05", 14.056)
    assert _agrees("156", 155.6) and not _agrees("156", 157.0)
    assert _agrees("inf", math.inf) and not _agrees("inf", 1e9)
