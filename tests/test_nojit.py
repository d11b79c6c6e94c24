"""Laws run as Python: ``NUMBA_DISABLE_JIT=1`` drives the same CVODE with a Python loop.

With numba's JIT disabled every law and equation is plain Python, so a law
can be stepped through in a debugger or measured for coverage.  A short
run of each paper controller and of a user's controller in such a process
must match the compiled runs of this one (same CVODE, same tolerances; the right-hand side
differs only in its rounding).
"""

import json
import subprocess
import sys
import textwrap

import numpy as np

import erectctl
from helpers import repo_env

T_FINAL = 0.2          # [s]: a few hundred right-hand-side evaluations per run

_USER_LAW = """
@erectctl.njit
def pi_law(t, xc, ref, meas, cp, y, dxc):
    e = ref[0] - meas[0]
    y[0] = cp[0] * e + cp[1] * xc[0]
    y[1] = y[0]
    dxc[0] = e

user = erectctl.Controller("PI", pi_law, {"kp": 40.0, "ki": 80.0}, measurements=("theta",),
                           states=("int_e",))
"""

_SCRIPT = textwrap.dedent("""
    import json, numba
    import erectctl
    assert numba.config.DISABLE_JIT
    """) + _USER_LAW + textwrap.dedent(f"""
    out = {{}}
    for name, ctrl in [(n, n) for n in erectctl.CONTROLLER_NAMES] + [("user", user)]:
        res = erectctl.simulate(ctrl, 1, t_final={T_FINAL})
        out[name] = {{"theta": res.signals["theta"].tolist(), "u1": res.signals["u1"].tolist(),
                     "n_rhs": res.n_rhs, "is_python": not hasattr(pi_law, "py_func")}}
    print(json.dumps(out))
    """)


def test_a_run_without_the_jit_matches_the_compiled_run(tmp_path):
    env = repo_env()
    env["NUMBA_DISABLE_JIT"] = "1"
    out = subprocess.run([sys.executable, "-c", _SCRIPT], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    python = json.loads(out.stdout.strip().splitlines()[-1])
    scope = {"erectctl": erectctl}
    exec(_USER_LAW, scope)
    for name, ctrl in [(n, n) for n in erectctl.CONTROLLER_NAMES] + [("user", scope["user"])]:
        assert python[name]["is_python"]
        res = erectctl.simulate(ctrl, 1, t_final=T_FINAL)
        np.testing.assert_allclose(python[name]["theta"], res.signals["theta"], rtol=1e-9,
                                   atol=1e-12)
        np.testing.assert_allclose(python[name]["u1"], res.signals["u1"], rtol=1e-7,
                                   atol=1e-9)
        # the same integrator takes the same path: counts within a few rounding-driven steps
        assert abs(python[name]["n_rhs"] - res.n_rhs) <= 0.02 * res.n_rhs
