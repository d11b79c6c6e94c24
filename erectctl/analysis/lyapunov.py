"""The matrix Lambda of Eq. 60 and where it is positive definite over the gains.

:func:`lyapunov_matrix` (:class:`LambdaCheck`), :func:`feasibility_map` and
its figure :func:`plot_feasibility`.

Layer: analysis.  Imports nothing of the package but the errors and
:mod:`erectctl.figures`.
"""

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validate import check_real
from ..errors import ParameterError
from ..figures import feasibility_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["LambdaCheck", "lyapunov_matrix", "feasibility_map", "plot_feasibility",
           "LAMBDA_GAINS", "PAPER_LAMBDA_GAINS"]

#: The gains that enter Lambda, in the order of :func:`lyapunov_matrix`.
LAMBDA_GAINS = ("k1", "k2", "k3", "k4", "kr")
#: The paper's values (Section 4) [1/s].
PAPER_LAMBDA_GAINS = {"k1": 10.0, "k2": 10.0, "k3": 30.0, "k4": 30.0, "kr": 20.0}


@dataclass(frozen=True, eq=False)
class LambdaCheck:
    """The matrix Lambda of Eq. 60 and its definiteness.

    Attributes
    ----------
    matrix : ndarray, shape (5, 5)
        Lambda in the coordinates z = (z1, z2, r, z3, z4).
    eigenvalues : ndarray, shape (5,)
        Its eigenvalues, ascending [1/s].
    kappa_min : float
        The smallest eigenvalue kappa_min(Lambda) of Eq. 61 [1/s].
    positive_definite : bool
        kappa_min > 0.
    gains : dict
        k1, k2, k3, k4, kr [1/s].
    coupling_sign : int
        +1 for Lambda as printed (+k3/2, +k4/2 in the r row), -1 for the
        opposite sign.
    """

    matrix: np.ndarray
    eigenvalues: np.ndarray
    kappa_min: float
    positive_definite: bool
    gains: dict
    coupling_sign: int


def _lambda_matrices(k1, k2, k3, k4, kr, sign):
    """Lambda for broadcastable gain arrays, shape (..., 5, 5)."""
    k1, k2, k3, k4, kr = np.broadcast_arrays(*(np.asarray(g, dtype=float)
                                               for g in (k1, k2, k3, k4, kr)))
    M = np.zeros(k1.shape + (5, 5))
    M[..., 0, 0], M[..., 1, 1], M[..., 2, 2], M[..., 3, 3], M[..., 4, 4] = k1, k2, kr, k3, k4
    M[..., 0, 1] = M[..., 1, 0] = -0.5
    M[..., 1, 2] = M[..., 2, 1] = -0.5
    M[..., 2, 3] = M[..., 3, 2] = 0.5 * sign * k3
    M[..., 2, 4] = M[..., 4, 2] = 0.5 * sign * k4
    return M


def lyapunov_matrix(*, k1: float, k2: float, k3: float, k4: float, kr: float,
                    coupling_sign: float = 1) -> LambdaCheck:
    """The matrix Lambda of Eq. 60 for the given gains, and whether it is positive definite.

    With z = (z1, z2, r, z3, z4), Eq. 59 reads V_dot = -z^T Lambda z
    - k_s r^2 + r N_tilde, so Lambda > 0 is the gain condition of the
    stability proof::

        [ k1   -1/2   0      0      0    ]
        [-1/2   k2   -1/2    0      0    ]
        [ 0    -1/2   kr   s k3/2  s k4/2]
        [ 0     0   s k3/2   k3     0    ]
        [ 0     0   s k4/2   0      k4   ]

    Parameters
    ----------
    k1, k2, k3, k4, kr : float
        The gains [1/s], in the normalisation of :mod:`erectctl.controllers`
        (keyword-only: five gains of one unit are easily swapped by position).
    coupling_sign : {1, -1}
        s above: +1 is Lambda as printed.  -z^T Lambda z with s = +1 gives the
        -k3 r z3 - k4 r z4 of Eq. 59 exactly; s = -1 is the other reading
        (shared/notes/reading-the-paper.md).  They are congruent by
        diag(1, 1, 1, -1, -1) -- flipping the sign of (z3, z4) -- so they
        have the same eigenvalues.

    Returns
    -------
    LambdaCheck

    Raises
    ------
    ParameterError
        For a gain that is not a finite number or a coupling_sign other than
        +1 or -1.

    Notes
    -----
    Eliminating z3, z4 (Schur complement of diag(k3, k4)), Lambda > 0 if and
    only if k3 > 0, k4 > 0, k1 > 0, k1 k2 > 1/4 and
    (kr - (k3 + k4)/4)(k1 k2 - 1/4) > k1/4: the thrust-error couplings use
    up (k3 + k4)/4 of kr.  The paper's gains leave kr - 15 = 5.

    Examples
    --------
    >>> from erectctl.analysis import lyapunov_matrix
    >>> check = lyapunov_matrix(k1=10, k2=10, k3=30, k4=30, kr=20)
    >>> check.positive_definite, round(check.kappa_min, 4)
    (True, 3.1828)
    >>> lyapunov_matrix(k1=0.1, k2=0.1, k3=30, k4=30, kr=20).positive_definite
    False
    """
    gains = {name: check_real(name, v, unit="1/s")
             for name, v in zip(LAMBDA_GAINS, (k1, k2, k3, k4, kr))}
    if coupling_sign not in (1, -1):
        raise ParameterError(f"coupling_sign = {coupling_sign!r} must be +1 or -1")
    # mypy takes the unpacked generator for all six arguments (it has five items)
    M = _lambda_matrices(*(gains[g] for g in LAMBDA_GAINS), coupling_sign)  # type: ignore[call-arg]
    eig = np.linalg.eigvalsh(M)
    M.setflags(write=False)
    eig.setflags(write=False)
    return LambdaCheck(matrix=M, eigenvalues=eig, kappa_min=float(eig[0]),
                       positive_definite=bool(eig[0] > 0.0), gains=gains,
                       coupling_sign=int(coupling_sign))


def _check_gain_name(name):
    if name not in LAMBDA_GAINS:
        raise ParameterError(f"unknown gain {name!r}; Lambda depends on "
                             f"{', '.join(LAMBDA_GAINS)}")


def feasibility_map(gain_x: str, gain_y: str, *, x_values: ArrayLike, y_values: ArrayLike,
                    gains: Mapping[str, float] | None = None, coupling_sign: float = 1
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """kappa_min(Lambda) over a grid of two gains, the others fixed.

    Parameters
    ----------
    gain_x, gain_y : str
        Two different names of :data:`LAMBDA_GAINS`.
    x_values, y_values : array_like
        Values of gain_x and gain_y [1/s].
    gains : dict, optional
        The fixed gains (default :data:`PAPER_LAMBDA_GAINS`); entries for
        gain_x and gain_y are ignored.
    coupling_sign : {1, -1}
        As in :func:`lyapunov_matrix`.

    Returns
    -------
    X, Y : ndarray, shape (len(y_values), len(x_values))
        The grid (``numpy.meshgrid`` layout).
    kappa_min : ndarray, same shape
        The smallest eigenvalue of Lambda [1/s]; Lambda > 0 where positive.
    """
    _check_gain_name(gain_x)
    _check_gain_name(gain_y)
    if gain_x == gain_y:
        raise ParameterError(f"gain_x and gain_y must differ, both are {gain_x!r}")
    fixed = dict(PAPER_LAMBDA_GAINS)
    if gains is not None:
        unknown = sorted(set(gains) - set(LAMBDA_GAINS))
        if unknown:
            raise ParameterError(f"unknown gain(s) {', '.join(unknown)}; Lambda depends "
                                 f"on {', '.join(LAMBDA_GAINS)}")
        fixed.update({k: check_real(k, v, unit="1/s") for k, v in gains.items()})
    xv = np.asarray(x_values, dtype=float).ravel()
    yv = np.asarray(y_values, dtype=float).ravel()
    if xv.size == 0 or yv.size == 0 or not (np.all(np.isfinite(xv))
                                            and np.all(np.isfinite(yv))):
        raise ParameterError("x_values and y_values must be non-empty and finite")
    X, Y = np.meshgrid(xv, yv)
    args = {k: np.full(X.shape, v) for k, v in fixed.items()}
    args[gain_x], args[gain_y] = X, Y
    # as in lyapunov_matrix: five unpacked gains, then the sign
    M = _lambda_matrices(*(args[g] for g in LAMBDA_GAINS), coupling_sign)  # type: ignore[call-arg]
    return X, Y, np.linalg.eigvalsh(M)[..., 0]


def plot_feasibility(gain_x: str = "kr", gain_y: str = "k3", *,
                     x_values: ArrayLike | None = None, y_values: ArrayLike | None = None,
                     gains: Mapping[str, float] | None = None,
                     path: str | os.PathLike[str] | None = None) -> "Figure":
    """Figure of where Lambda > 0 over two gains of the user's choice.

    :func:`feasibility_map` drawn by :func:`erectctl.figures.feasibility_figure`:
    filled contours of kappa_min(Lambda) [1/s], the boundary kappa_min = 0
    as a thick line, the infeasible region hatched, and the chosen (default:
    the paper's) gains marked.

    Parameters
    ----------
    gain_x, gain_y : str
        Names of :data:`LAMBDA_GAINS`.
    x_values, y_values : array_like, optional
        Grids [1/s] (default 0 .. 2.5 times the fixed value, 201 points).
    gains : dict, optional
        The fixed gains and the marked point (default the paper's).
    path : str or path-like, optional
        If given, the figure is saved there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fixed = dict(PAPER_LAMBDA_GAINS)
    if gains is not None:
        fixed.update(gains)
    if x_values is None:
        x_values = np.linspace(0.0, 2.5 * fixed.get(gain_x, 1.0), 201)
    if y_values is None:
        y_values = np.linspace(0.0, 2.5 * fixed.get(gain_y, 1.0), 201)
    X, Y, kap = feasibility_map(gain_x, gain_y, x_values=x_values, y_values=y_values,
                                gains=fixed)
    check = lyapunov_matrix(**{g: fixed[g] for g in LAMBDA_GAINS})
    return feasibility_figure(X, Y, kap, gain_x=gain_x, gain_y=gain_y,
                              fixed={g: fixed[g] for g in LAMBDA_GAINS},
                              kappa_fixed=check.kappa_min, path=path)
