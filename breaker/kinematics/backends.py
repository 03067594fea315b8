"""QP backends for the differential IK: ``min 0.5 x^T H x + c^T x  s.t.  G x <= h``.

One small class per solver, each keeping its warm-start state across control cycles:

* ``daqp``: dual active-set solver, called directly: a persistent model, warm-started with the
  previous working set.
  The default (measured fastest on this problem, and exact: ``benchmarks/ik.py``).
* ``quadprog``: Goldfarb-Idnani dual active set, called directly (it cannot be warm-started).
* ``proxqp``: proxsuite's dense ProxQP, a persistent problem warm-started with the previous
  primal and dual solution.
* ``osqp``: OSQP (ADMM), a persistent problem with a fixed dense pattern, warm-started; its
  answer is only accurate to its tolerances (the IK's exact check cuts back any overshoot).
* ``qpsolvers:<name>``: any solver through :func:`qpsolvers.solve_qp` (with ``initvals``).

Backend exceptions are re-raised as :class:`QpSolverError`; a solver that finds no solution
returns ``None``.
"""

from __future__ import annotations

import abc
import importlib.util
from collections.abc import Callable
from typing import Any

import numpy as np

from breaker.errors import QpSolverError, UnknownName

#: Preference order of the default backend (fastest exact first, as measured).
PREFERENCE = ("daqp", "quadprog", "proxqp", "osqp")

_INF = 1e20


class QpBackend(abc.ABC):
    """A QP solver for problems of one fixed shape, reused across control cycles."""

    #: The backend's name.
    name: str = ""

    #: True if the backend's solution satisfies the constraints to machine precision.
    exact: bool = True

    @abc.abstractmethod
    def solve(
        self,
        H: np.ndarray,
        c: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Minimise ``0.5 x^T H x + c^T x`` s.t. ``G x <= h``, ``lb <= x <= ub``; None if infeasible.

        Raises:
            QpSolverError: The solver raised an error.
        """

    def solve_stacked(
        self,
        H: np.ndarray,
        c: np.ndarray,
        G: np.ndarray,
        upper: np.ndarray,
        lower: np.ndarray,
        nb: int,
    ) -> np.ndarray | None:
        """:meth:`solve` with the box and the rows' bounds stacked: ``lower[:nb] <= x <=
        upper[:nb]``, ``G x <= upper[nb:]`` (``lower[nb:]`` unused); daqp takes them so.

        Raises:
            QpSolverError: The solver raised an error.
        """
        return self.solve(H, c, G, upper[nb:], lower[:nb], upper[:nb])

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget the warm start."""


class DaqpBackend(QpBackend):
    """daqp, called directly, warm-started with the previous solve's working set.

    A persistent ``daqp.Model`` keeps its workspace and its final working set between control
    cycles; a problem of a new shape (or after a failed solve) is set up afresh. With a daqp
    older than its ``Model``, each cycle calls ``daqp.solve`` with the previous active set.
    """

    name = "daqp"

    def __init__(self) -> None:
        import daqp

        self._daqp = daqp
        self._solve = daqp.solve
        self._persistent = hasattr(daqp, "Model")
        self._model: Any = None
        self._sense: np.ndarray | None = None
        # bound vectors (simple bounds first), reused while the problem's shape is unchanged
        self._shape = (-1, -1, -1)  # variables, simple bounds, rows
        self._no_box = np.zeros(0)
        self._upper = np.zeros(0)
        self._lower = np.zeros(0)

    def reset(self) -> None:
        """Forget the warm start."""
        self._model = None
        self._sense = None

    def solve(
        self,
        H: np.ndarray,
        c: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Solve with daqp (see :meth:`QpBackend.solve`); a box is passed as simple bounds."""
        if lb is None or ub is None:
            lb = ub = self._no_box
        nb = lb.size
        shape = (c.size, nb, h.size)
        upper, lower = self._upper, self._lower
        if shape != self._shape:
            upper = self._upper = np.zeros(nb + h.size)
            lower = self._lower = np.full(nb + h.size, -_INF)
            self._shape = shape
            self.reset()
        if nb:
            upper[:nb] = ub
            lower[:nb] = lb
        upper[nb:] = h
        try:
            if not self._persistent or not upper.size:
                return self._solve_once(H, c, G, upper, lower)
            model = self._model
            if model is None:
                model = self._daqp.Model()
                if model.setup(H, c, G, upper, lower)[0] < 0:
                    return None
                self._model = model
            else:
                # daqp indexes A's first row even when it has none: only simple bounds, no A
                a_rows = G if G.shape[0] else None
                model.update(H=H, f=c, A=a_rows, bupper=upper, blower=lower)
            x, _, flag, _ = model.solve()
        except Exception as err:  # daqp raises plain exceptions
            self.reset()
            raise QpSolverError(self.name, str(err)) from err
        if flag < 1:
            self._model = None
            return None
        return x  # type: ignore[no-any-return]

    def solve_stacked(
        self,
        H: np.ndarray,
        c: np.ndarray,
        G: np.ndarray,
        upper: np.ndarray,
        lower: np.ndarray,
        nb: int,
    ) -> np.ndarray | None:
        """Solve with daqp (see :meth:`QpBackend.solve_stacked`): the bounds are passed as they
        are (``lower[nb:]`` must be ``-1e20`` or lower), without copies."""
        shape = (c.size, nb, upper.size - nb)
        model = self._model
        if model is None or shape != self._shape or not self._persistent or not G.shape[0]:
            return self.solve(H, c, G, upper[nb:], lower[:nb], upper[:nb])
        try:
            model.update(H, c, G, upper, lower)
            x, _, flag, _ = model.solve()
        except Exception as err:  # daqp raises plain exceptions
            self.reset()
            raise QpSolverError(self.name, str(err)) from err
        if flag < 1:
            self._model = None
            return None
        return x  # type: ignore[no-any-return]

    def _solve_once(
        self, H: np.ndarray, c: np.ndarray, G: np.ndarray, upper: np.ndarray, lower: np.ndarray
    ) -> np.ndarray | None:
        """One ``daqp.solve``, warm-started with the previous solve's active set."""
        sense = self._sense
        if sense is None:
            sense = np.zeros(upper.size, dtype=np.int32)
        x, _, flag, info = self._solve(H, c, G, upper, lower, sense)
        if flag < 1:
            self._sense = None
            return None
        self._sense = (info["lam"] != 0.0).astype(np.int32)
        return x  # type: ignore[no-any-return]


class QuadprogBackend(QpBackend):
    """quadprog, called directly (no warm start: the dual method starts unconstrained)."""

    name = "quadprog"

    def __init__(self) -> None:
        import quadprog

        self._solve = quadprog.solve_qp

    def solve(
        self,
        H: np.ndarray,
        c: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Solve with quadprog (see :meth:`QpBackend.solve`)."""
        G, h = _box_rows(G, h, lb, ub)
        try:
            x = self._solve(H, -c, -G.T, -h, 0)[0]
        except ValueError as err:
            if "constraints are inconsistent" in str(err):
                return None
            raise QpSolverError(self.name, str(err)) from err
        return np.asarray(x)


class ProxqpBackend(QpBackend):
    """proxsuite's dense ProxQP: a persistent problem, warm-started with the last solution."""

    name = "proxqp"
    exact = False

    def __init__(self, eps_abs: float = 1e-9) -> None:
        from proxsuite import proxqp

        self._proxqp = proxqp
        self._eps = eps_abs
        self._qp: Any = None
        self._shape: tuple[int, int] = (0, 0)

    def reset(self) -> None:
        """Forget the warm start."""
        self._qp = None

    def solve(
        self,
        H: np.ndarray,
        c: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Solve with ProxQP (see :meth:`QpBackend.solve`)."""
        G, h = _box_rows(G, h, lb, ub)
        px = self._proxqp
        n, m = c.size, h.size
        lower = np.full(m, -_INF)
        try:
            if self._qp is None or self._shape != (n, m):
                qp = px.dense.QP(n, 0, m)
                qp.settings.eps_abs = self._eps
                qp.settings.eps_rel = 0.0
                qp.settings.initial_guess = px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                qp.settings.verbose = False
                qp.init(H, c, None, None, G, lower, h)
                self._qp, self._shape = qp, (n, m)
            else:
                qp = self._qp
                qp.update(H, c, None, None, G, lower, h)
            qp.solve()
        except Exception as err:  # proxsuite raises plain exceptions
            raise QpSolverError(self.name, str(err)) from err
        status = qp.results.info.status
        if status != px.QPSolverOutput.PROXQP_SOLVED:
            self._qp = None
            return None
        return np.array(qp.results.x)


class OsqpBackend(QpBackend):
    """OSQP with a fixed dense sparsity pattern, updated and warm-started every cycle."""

    name = "osqp"
    exact = False

    def __init__(self, eps_abs: float = 1e-6) -> None:
        import osqp
        from scipy import sparse

        self._osqp = osqp
        self._sparse = sparse
        self._eps = eps_abs
        self._prob: Any = None
        self._shape: tuple[int, int] = (0, 0)

    def reset(self) -> None:
        """Forget the warm start."""
        self._prob = None

    def solve(
        self,
        H: np.ndarray,
        c: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Solve with OSQP (see :meth:`QpBackend.solve`)."""
        G, h = _box_rows(G, h, lb, ub)
        n, m = c.size, h.size
        sp = self._sparse
        # values in column-major order of the full upper triangle / the full matrix
        iu = np.triu_indices(n)
        order = np.lexsort((iu[0], iu[1]))
        p_rows, p_cols = iu[0][order], iu[1][order]
        px = H[p_rows, p_cols]
        ax = G.T.reshape(-1)
        lower = np.full(m, -np.inf)
        try:
            if self._prob is None or self._shape != (n, m):
                P = sp.csc_matrix((np.ones_like(px), (p_rows, p_cols)), shape=(n, n))
                P.data[:] = px
                A = sp.csc_matrix(np.ones((m, n)))
                A.data[:] = ax
                prob = self._osqp.OSQP()
                prob.setup(P, c, A, lower, h, verbose=False, warm_starting=True, eps_abs=self._eps,
                           eps_rel=0.0, polishing=False)  # fmt: skip
                self._prob, self._shape = prob, (n, m)
            else:
                prob = self._prob
                prob.update(Px=px, Ax=ax, q=c, l=lower, u=h)
            res = prob.solve(raise_error=False)
        except Exception as err:  # OSQP raises plain exceptions
            raise QpSolverError(self.name, str(err)) from err
        if res.info.status_val not in (1, 2):  # solved, solved inaccurate
            self._prob = None
            return None
        return np.asarray(res.x)


class QpsolversBackend(QpBackend):
    """Any solver through :func:`qpsolvers.solve_qp`, warm-started with ``initvals``.

    Args:
        solver: A name in :data:`qpsolvers.available_solvers`.
    """

    exact = False

    def __init__(self, solver: str) -> None:
        import qpsolvers

        self._qpsolvers = qpsolvers
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        self._x: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the warm start."""
        self._x = None

    def solve(
        self,
        H: np.ndarray,
        c: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Solve through qpsolvers (see :meth:`QpBackend.solve`)."""
        init = self._x if self._x is not None and self._x.size == c.size else None
        try:
            x = self._qpsolvers.solve_qp(
                H,
                c,
                G if G.size else None,
                h if h.size else None,
                lb=lb,
                ub=ub,
                solver=self.solver,
                initvals=init,
            )
        except Exception as err:  # qpsolvers re-raises backend errors as its own types
            raise QpSolverError(self.name, str(err)) from err
        self._x = None if x is None else np.asarray(x)
        return self._x


def _box_rows(
    G: np.ndarray, h: np.ndarray, lb: np.ndarray | None, ub: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """``G x <= h`` with the box ``lb <= x <= ub`` appended as rows."""
    if lb is None or ub is None:
        return G, h
    eye = np.eye(lb.size)
    return np.concatenate([G, eye, -eye]), np.concatenate([h, ub, -lb])


_DIRECT: dict[str, tuple[str, Callable[[], QpBackend]]] = {
    "daqp": ("daqp", DaqpBackend),
    "quadprog": ("quadprog", QuadprogBackend),
    "proxqp": ("proxsuite", ProxqpBackend),
    "osqp": ("osqp", OsqpBackend),
}


def available_backends() -> tuple[str, ...]:
    """Names of the backends whose solver is installed (direct ones, then ``qpsolvers:*``)."""
    names = [
        name
        for name, (module, _) in _DIRECT.items()
        if importlib.util.find_spec(module) is not None
    ]
    try:
        import qpsolvers

        names += [f"qpsolvers:{s}" for s in qpsolvers.available_solvers]
    except ImportError:  # pragma: no cover - qpsolvers is a dependency
        pass
    return tuple(names)


def default_backend_name() -> str:
    """The preferred installed backend (see :data:`PREFERENCE`).

    Raises:
        UnknownName: No QP solver is installed.
    """
    available = available_backends()
    for name in PREFERENCE:
        if name in available:
            return name
    if available:
        return available[0]
    raise UnknownName("QP solver", "(default)", PREFERENCE)


def make_backend(name: str | None = None) -> QpBackend:
    """A fresh backend by name; None picks :func:`default_backend_name`.

    Raises:
        UnknownName: The solver is not known or not installed; lists the available ones.
    """
    name = default_backend_name() if name is None else name
    available = available_backends()
    if name not in available:
        raise UnknownName("QP solver", name, available)
    if name in _DIRECT:
        return _DIRECT[name][1]()
    return QpsolversBackend(name.split(":", 1)[1])
