"""Power audit of a closed-loop run: the power of every element of the plant.

:func:`power_balance` evaluates, at every sample of a
:class:`~erectctl.simulation.SimulationResult`, the power each element
delivers to the stored energy (:func:`erectctl.model.dynamics.plant_powers`,
from the very flow and force functions that ``plant_rhs`` integrates) and the
rates of the stored energies (:func:`erectctl.model.dynamics.plant_storage_rates`),
then checks

* passivity: every passive element's power is <= 0 at every sample (to
  within rounding, :data:`ROUNDING` times the largest power at that sample);
* the balance: sum(powers) = dE/dt pointwise, and E(t) - E(0) = the
  integral of sum(powers) over the run (trapezoidal rule on the samples),
  relative to the work the pumps supply.

Sources: the main pumps (hydraulic power (h(P_Z) - h(P_F)) Q_disp, with
h(P) = beta expm1(P/beta) the power per unit flow of :func:`oil_potential
<erectctl.model.hydraulics.oil_potential>`), the charge pumps of the limited
supply (charge.supply = "limited": (h(P_c) - h(P_min)) Q_charge_pump, the
input power of each charge pump, lossless), the charge supply of the
unlimited idealisation (h(P_charge) times the net flow it gives the lines;
negative into its implicit relief), the tank (make-up and charge-pump
suction in, relief flows out, at h(P_min)) and the disturbance
(-d theta_dot).  Their negative parts are energy the sources take back: the
pump motoring (regenerated to the shaft), the unlimited charge supply taking
drained oil, the disturbance doing negative work.  The limited supply's
charge relief (-(h(P_c) - h(P_min)) Q_relief) is a passive element, and its
charge circuits (node oil and accumulator gas) a stored energy
(``charge_circuit``).

Layer: analysis.  Imports the model layer and :mod:`erectctl.figures`.
"""

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._jit import njit
from ..model.parameters import Parameters
from ..simulation.results import SimulationResult
from ..model import packing as L
from ..model.dynamics import (N_POWERS, N_STATES, N_STORAGE, POWER_NAMES, STORAGE_NAMES,
                              plant_energy, plant_powers, plant_rhs, plant_storage_rates)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["PowerBalance", "power_balance", "power_series", "SOURCES", "PASSIVE", "NOT_PASSIVE",
           "ROUNDING", "ENERGY_GROUPS", "plot_power_balance"]

#: Elements that may supply energy.
SOURCES = ("pump1", "pump2", "charge_supply1", "charge_supply2", "charge_pump1",
           "charge_pump2", "tank1", "tank2", "disturbance")
#: The ideal three-way valve of Eq. 15 (fluid.circuit = "ideal"), audited as a
#: valve from the charge circuit: it is a flow source and is not passive.
NOT_PASSIVE = ("ideal_valve1", "ideal_valve2")
#: Elements that must never deliver energy (the ideal valve included: the
#: check must be able to fail).
PASSIVE = tuple(n for n in POWER_NAMES if n not in SOURCES)
#: Relative rounding allowance of the passivity check.
ROUNDING = 1e-9

#: Groups of elements of the energy-flow figure and of :meth:`PowerBalance.grouped`.
ENERGY_GROUPS = {
    "main pumps": ("pump1", "pump2"),
    "charge circuit": ("charge_supply1", "charge_supply2", "charge_pump1", "charge_pump2"),
    "disturbance": ("disturbance",),
    "ideal valve (Eq. 15)": NOT_PASSIVE,
    "valves (checks, shuttle, reliefs, make-up) and tank": (
        "charge_check1", "charge_check2", "shuttle1", "shuttle2", "relief1", "relief2",
        "makeup1", "makeup2", "tank1", "tank2", "charge_relief1", "charge_relief2"),
    "leakage (pump, cylinder)": ("pump_leak1", "pump_leak2", "cyl_leak1", "cyl_leak2"),
    "seal friction": ("seal1", "seal2"),
    "load friction": ("load_friction",),
    "contacts, twist damping": ("contact1", "contact2", "twist_damping"),
}


@njit
def power_series(X, U1, U2, D, p):
    """Powers, storage rates and stored energy at every sample.

    Parameters
    ----------
    X : ndarray (n, >= 24)
        Plant states first (the controller states after them are ignored).
    U1, U2 : ndarray (n,)
        Pump commands [V] (the plant saturates them).
    D : ndarray (n,)
        Disturbance moment [N m].
    p : ndarray
        Packed plant parameters.

    Returns
    -------
    powers : ndarray (n, N_POWERS) [W]
    storage : ndarray (n, N_STORAGE) [W]
    energy : ndarray (n,) [J]
    """
    n = X.shape[0]
    pw = np.empty((n, N_POWERS))
    st = np.empty((n, N_STORAGE))
    en = np.empty(n)
    for i in range(n):
        x = X[i, :N_STATES].copy()
        dx = plant_rhs(0.0, x, U1[i], U2[i], D[i], p)
        pw[i] = plant_powers(0.0, x, U1[i], U2[i], D[i], p)
        st[i] = plant_storage_rates(x, dx, p)
        en[i] = plant_energy(x, p)
    return pw, st, en


def _cumtrapz(y, t):
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


@dataclass(frozen=True, eq=False)
class PowerBalance:
    """The power audit of one run (see the module docstring).

    Attributes
    ----------
    t : ndarray
        Sample times [s].
    powers : dict
        :data:`erectctl.model.dynamics.POWER_NAMES` -> power [W] delivered to
        the stored energy (<= 0 for a passive element).
    storage : dict
        :data:`erectctl.model.dynamics.STORAGE_NAMES` -> rate of that stored
        energy [W].
    energy : ndarray
        Stored energy E(t) [J] (:func:`erectctl.model.dynamics.plant_energy`).
    work : dict
        Integral of each power over the run [J].
    supplied : float
        Work of the sources' positive parts [J].
    pump_work : float
        Work of the main pumps' positive part [J].
    rate_residual : float
        max_t |sum(powers) - sum(storage)| / max_t sum(|powers|) [-].
    residual : float
        max_t |E(t) - E(0) - integral of sum(powers)| / pump_work [-].
    violations : dict
        Checked element -> max_t (power / scale) where above :data:`ROUNDING`,
        scale = the largest |power| at that sample (empty: passive).
    """

    t: np.ndarray
    powers: dict
    storage: dict
    energy: np.ndarray
    work: dict
    supplied: float
    pump_work: float
    rate_residual: float
    residual: float
    violations: dict

    @property
    def passive(self) -> bool:
        """True when no checked element delivers energy at any sample."""
        return not self.violations

    def table(self) -> list[tuple[str, float]]:
        """Rows (element, work [J]) sorted by magnitude."""
        return sorted(self.work.items(), key=lambda kv: -abs(kv[1]))

    def grouped(self) -> dict[str, np.ndarray]:
        """{group of :data:`ENERGY_GROUPS`: cumulative work [J] along ``t``}."""
        return {name: np.asarray(sum(_cumtrapz(self.powers[m], self.t) for m in members))
                for name, members in ENERGY_GROUPS.items()}

    def positive_work(self, name: str) -> float:
        """Work of the positive part of element ``name``'s power [J]."""
        return float(_cumtrapz(np.maximum(self.powers[name], 0.0), self.t)[-1])


def power_balance(result: SimulationResult, params: Parameters | None = None,
                  disturbance: bool = True, check: Sequence[str] = PASSIVE) -> PowerBalance:
    """The power audit of a closed-loop run.

    Parameters
    ----------
    result : SimulationResult
        Holds the states (``result.states``, plant states first), the times
        and the plant inputs u1, u2 (``result.signals``).
    params : Parameters, optional
        The plant the run used (default :class:`erectctl.Parameters`).
    disturbance : bool
        Whether the run had d(t) = amplitude sin(omega t).
    check : tuple of str
        Elements whose passivity is checked (default :data:`PASSIVE`).

    Returns
    -------
    PowerBalance
    """
    from ..model.parameters import resolve_parameters
    params = resolve_parameters(params)
    if result.states is None:
        raise ValueError("power_balance needs the states of the run (result.states)")
    p = params.packed()
    t = np.asarray(result.t, dtype=float)
    X = np.ascontiguousarray(result.states, dtype=float)
    u1 = np.ascontiguousarray(result.signals["u1"], dtype=float)
    u2 = np.ascontiguousarray(result.signals["u2"], dtype=float)
    d = (p[L.DIST_amplitude] * np.sin(p[L.DIST_omega] * t) if disturbance
         else np.zeros_like(t))
    pw, st, en = power_series(X, u1, u2, d, p)
    powers = {n: pw[:, i] for i, n in enumerate(POWER_NAMES)}
    storage = {n: st[:, i] for i, n in enumerate(STORAGE_NAMES)}
    total = pw.sum(axis=1)
    scale = np.abs(pw).max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    rate_residual = float(np.max(np.abs(total - st.sum(axis=1))) / np.max(np.abs(pw).sum(axis=1)))
    work = {n: float(_cumtrapz(powers[n], t)[-1]) for n in POWER_NAMES}
    supplied = float(sum(_cumtrapz(np.maximum(powers[n], 0.0), t)[-1] for n in SOURCES))
    pump_work = float(sum(_cumtrapz(np.maximum(powers[n], 0.0), t)[-1]
                          for n in ("pump1", "pump2")))
    drift = en - en[0] - _cumtrapz(total, t)
    residual = float(np.max(np.abs(drift)) / pump_work)
    violations = {}
    for n in check:
        worst = float(np.max(powers[n] / scale))
        if worst > ROUNDING:
            violations[n] = worst
    return PowerBalance(t=t, powers=powers, storage=storage, energy=en, work=work,
                        supplied=supplied, pump_work=pump_work, rate_residual=rate_residual,
                        residual=residual, violations=violations)


def plot_power_balance(balance: PowerBalance, path: str | os.PathLike[str] | None = None,
                       title: str = "") -> "Figure":
    """Energy-flow figure of a run (:func:`erectctl.figures.energy_flow_figure`)."""
    from ..figures import energy_flow_figure
    grouped = balance.grouped()
    return energy_flow_figure(balance.t, grouped, balance.energy - balance.energy[0],
                              pump_work=balance.pump_work, residual=balance.residual,
                              path=path, title=title)
