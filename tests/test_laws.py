"""The law registry (erectctl.simulation.laws): a toy built-in law on every engine.

A proportional law on the angle error with a synchronisation term on the
two extensions is registered exactly as the paper's laws are (three
module-level specialisations, two CVODE callbacks, one ``register_law``
call) and run on the compiled engine (CVODE), on the python-control blocks
(``engine="control"``) and sampled (``sample_time``).  The three runs must
agree: the two continuous engines integrate the same equations at the same
tolerances, and a sampled run at a short period tends to the continuous loop.
"""

import numpy as np
import pytest

import erectctl
from erectctl import ParameterError
from erectctl._jit import njit
from erectctl.simulation import fused, laws, userlaws
from erectctl.simulation.cvcall import jac_into, rhs_into
from erectctl.simulation.cvode import rhs_cfunc
from erectctl.simulation.sampled import sampled_loop
import toy_laws

CASE = 1
HORIZON = 3.0                 # [s]: lift-off (t ~ 1.8 s) and the start of the erection
KP, KS = 60.0, 100.0          # [V/rad], [V/m]
SAMPLE_TIME = 2.5e-4          # [s]
#: Relative gap of M_e allowed between the two continuous engines, both at
#: rtol 1e-6 with the same atol (the paper's runs differ by <= 5e-5).
ENGINE_TOLERANCE = 1e-3
#: Relative gap of M_e allowed between the run sampled every 0.25 ms and the
#: continuous one (zero-order hold: a delay of T/2).  Measured: 4e-5 on the
#: tracking and 8e-6 on the sync M_e; at rtol 1e-8 the continuous M_e move
#: by less than 1e-6.  (With ks = 300 V/m the sync error falls to ~0.3 mm of
#: stick-slip set by the integrator's tolerance, 0.316 mm at rtol 1e-6 and
#: 0.334 at 1e-8, which no comparison can use.)
SAMPLED_TOLERANCE = 1e-3


# -- the registration block of a built-in law (as in erectctl/simulation/laws.py)
@njit
def rhs_p_sync(t, x, p):
    return fused.closed_loop_rhs(t, x, p, toy_laws.p_sync_law)


@njit
def series_p_sync(ts, X, p):
    return fused.closed_loop_series(ts, X, p, toy_laws.p_sync_law)


@njit
def sampled_p_sync(h, p, xc0, T, tau, n, t_out, X, XC, Y, U, sens, rate, a, seed, steps):
    return sampled_loop(h, toy_laws.p_sync_law, p, xc0, T, tau, n, t_out, X, XC, Y, U, sens,
                        rate, a, seed, steps)


def _rhs_c_p_sync(t, y, ydot, ud):
    return rhs_into(rhs_p_sync, t, y, ydot, ud)


def _jac_c_p_sync(t, y, fy, jac, ud, tmp1, tmp2, tmp3):
    return jac_into(rhs_p_sync, t, y, fy, jac, ud)


FUNCTIONS = laws.register_law(toy_laws.p_sync_law, rhs=rhs_p_sync, series=series_p_sync,
                              sampled=sampled_p_sync, rhs_callback=_rhs_c_p_sync,
                              jac_callback=_jac_c_p_sync)


def _controller(ks=KS):
    return erectctl.Controller("P-sync", toy_laws.p_sync_law, {"kp": KP, "ks": ks},
                               measurements=("theta", "xp1", "xp2"),
                               outputs=("u1", "u2", "e"))


@pytest.fixture(scope="module")
def runs():
    ctrl = _controller()
    return {
        "compiled": erectctl.simulate(ctrl, CASE, t_final=HORIZON),
        "control": erectctl.simulate(ctrl, CASE, engine="control", t_final=HORIZON),
        "sampled": erectctl.simulate(ctrl, CASE, t_final=HORIZON, sample_time=SAMPLE_TIME),
    }


def test_every_engine_reads_the_registration():
    ctrl = _controller()
    fns = laws.loop_functions(ctrl)
    assert fns is FUNCTIONS and fns.cached
    assert (fns.rhs, fns.series, fns.sampled) == (rhs_p_sync, series_p_sync, sampled_p_sync)
    assert toy_laws.p_sync_law in laws.registered_laws()
    prob = erectctl.simulation.closed_loop_problem(ctrl, CASE)
    assert prob.functions is FUNCTIONS
    # the cfunc CVODE calls is the registered module-level callback's
    assert rhs_cfunc(rhs_p_sync).__wrapped__ is _rhs_c_p_sync


def test_the_engines_agree_on_the_toy_law(runs):
    compiled, control, sampled = runs["compiled"], runs["control"], runs["sampled"]
    for res in runs.values():
        assert res.t[-1] == pytest.approx(HORIZON)
        assert res.tracking.Me > 1e-4                      # the law does act: a real error
    for name in ("tracking", "sync"):
        ref = getattr(compiled, name).Me
        assert abs(getattr(control, name).Me - ref) <= ENGINE_TOLERANCE * ref, name
        assert abs(getattr(sampled, name).Me - ref) <= SAMPLED_TOLERANCE * ref, name
    # the law's own output, the error e, is the tracking error the results compute
    np.testing.assert_allclose(compiled.signals["e"], -compiled.signals["tracking_error"],
                               atol=1e-12)
    # the sync term acts: the pumps differ by 2 ks (xp1 - xp2), and without it the
    # extensions drift apart ten times as far (measured: 1.07 mm against 0.108 mm)
    s = compiled.signals
    np.testing.assert_allclose(s["u2"] - s["u1"], 2.0 * KS * (s["xp1"] - s["xp2"]),
                               atol=1e-9)
    unsynced = erectctl.simulate(_controller(ks=0.0), CASE, t_final=HORIZON)
    assert compiled.sync.Me < 0.2 * unsynced.sync.Me


def test_an_unregistered_law_gets_its_cached_loop_module_once_per_process():
    @njit
    def p_law(t, xc, ref, meas, cp, y, dxc):
        y[0] = cp[0] * (ref[0] - meas[0])
        y[1] = y[0]

    ctrl = erectctl.Controller("P", p_law, {"kp": 50.0}, measurements=("theta",))
    fns = laws.loop_functions(ctrl)
    # the generated module of erectctl.simulation.userlaws: kept on disk like the paper's
    assert fns.cached and laws.loop_functions(ctrl) is fns
    assert laws.register_law(p_law) is fns                 # registering again: the same
    module = userlaws.loop_module(p_law)
    assert (fns.rhs, fns.series, fns.sampled) == (module.rhs, module.series, module.sampled)
    assert module._holder.law is p_law


def test_a_law_without_a_source_file_gets_closures_once_per_process():
    scope = {"njit": njit}
    exec("@njit\ndef p_law(t, xc, ref, meas, cp, y, dxc):\n"     # a prompt's law: no file
         "    y[0] = cp[0] * (ref[0] - meas[0])\n    y[1] = y[0]\n", scope)
    ctrl = erectctl.Controller("P", scope["p_law"], {"kp": 50.0}, measurements=("theta",))
    assert userlaws.loop_module(ctrl.law) is None
    fns = laws.loop_functions(ctrl)
    assert not fns.cached and laws.loop_functions(ctrl) is fns


def _gain_law(gain):
    @njit
    def law(t, xc, ref, meas, cp, y, dxc):
        y[0] = gain * cp[0] * (ref[0] - meas[0])
        y[1] = y[0]
    return law


def test_closures_of_one_factory_each_run_their_own_law():
    """Two laws from one factory share file, name and line; a disk module keyed by
    those would serve the first to both (the frequency-response probe of
    analysis.frest wraps every controller's law in one such factory)."""
    laws_ = [_gain_law(1.0), _gain_law(-1.0)]
    assert all(userlaws.loop_key(law) is None for law in laws_)
    runs = [erectctl.simulate(erectctl.Controller("P", law, {"kp": 50.0},
                                                  measurements=("theta",)),
                              CASE, t_final=0.05) for law in laws_]
    u = [run.signals["u1"] for run in runs]
    assert np.max(np.abs(u[0])) > 0.0
    np.testing.assert_allclose(u[1][1:], -u[0][1:], rtol=0.2, atol=1e-3 * np.max(np.abs(u[0])))


def test_registration_refuses_what_it_cannot_use():
    with pytest.raises(ParameterError, match="numba-compiled"):
        laws.register_law(lambda *a: None)
    with pytest.raises(ParameterError, match="together"):
        laws.register_law(toy_laws.p_sync_law, rhs=rhs_p_sync)
    with pytest.raises(ParameterError, match="other functions"):
        laws.register_law(toy_laws.p_sync_law, rhs=series_p_sync, series=rhs_p_sync,
                          sampled=sampled_p_sync)
