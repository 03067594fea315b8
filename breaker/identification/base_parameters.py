"""Base (identifiable) parameters: the independent combinations of the full parameter vector.

Some columns of the regressor are zero or linear combinations of others on every trajectory
(the slew housing's mass never moves against gravity, a link's mass along its joint axis is
invisible, ...). QR decomposition with column pivoting of a regressor stacked over random
configurations, velocities and accelerations finds them (Gautier 1990): with ``W P = Q R`` of
rank r, the first r pivoted columns are independent and the rest satisfy ``W_d = W_i beta``,
so ``W phi = W_i (phi_i + beta phi_d)`` and the base parameters are ``K phi`` with
``K = [I  beta]`` (columns put back in order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from breaker.errors import IdentificationError
from breaker.identification.regressor import ParameterLayout, full_regressor, layout
from breaker.model import Boom


@dataclass(frozen=True)
class BaseParameters:
    """The identifiable combinations of a boom's parameters.

    Attributes:
        layout: The full parameter layout.
        independent: Columns of the full regressor that form the base regressor, shape (r,).
        K: Map from full to base parameters, ``beta = K phi``, shape (r, size).
    """

    layout: ParameterLayout
    independent: np.ndarray
    K: np.ndarray

    @property
    def rank(self) -> int:
        """Number of base parameters."""
        return int(self.independent.size)

    def base(self, phi: np.ndarray) -> np.ndarray:
        """Base parameters of a full parameter vector."""
        out: np.ndarray = self.K @ np.asarray(phi, float)
        return out

    def reduce(self, w: np.ndarray) -> np.ndarray:
        """The base regressor: the independent columns of a full regressor ``w`` (..., size)."""
        out: np.ndarray = np.asarray(w)[..., self.independent]
        return out

    @property
    def names(self) -> tuple[str, ...]:
        """Each base parameter as its combination of full parameters, e.g. ``"boom.mx + 2.8 arm.m"``."""
        full = self.layout.names
        out = []
        for i, row in enumerate(self.K):
            lead = full[self.independent[i]]
            terms = [lead]
            for j in np.flatnonzero(np.abs(row) > 1e-9):
                if j == self.independent[i]:
                    continue
                terms.append(f"{row[j]:+.4g} {full[j]}")
            out.append(" ".join(terms))
        return tuple(out)


def base_parameters(
    boom: Boom,
    directional: bool = False,
    offsets: bool = False,
    samples: int = 200,
    seed: int = 0,
    tol: float = 1e-8,
) -> BaseParameters:
    """Find the base parameters of ``boom`` from a regressor over random states.

    Args:
        boom: The boom (only its kinematics matter).
        directional: Separate friction for extension and retraction.
        offsets: A constant force column per actuator.
        samples: Number of random (q, v, a) samples stacked.
        seed: Random seed.
        tol: Relative rank tolerance on the diagonal of R (unit-norm columns).

    Raises:
        IdentificationError: ``samples`` is too small for the number of parameters.
    """
    lay = layout(boom, directional, offsets)
    if samples * boom.nq < lay.size:
        raise IdentificationError(
            "option 'samples'", f"{samples} samples give {samples * boom.nq} rows, need >= {lay.size}"
        )
    rng = np.random.default_rng(seed)
    q = rng.uniform(boom.q_lower, boom.q_upper, (samples, boom.nq))
    v = rng.uniform(-1.0, 1.0, (samples, boom.nq)) * boom.v_max
    a = rng.uniform(-1.0, 1.0, (samples, boom.nq)) * boom.v_max
    w = full_regressor(boom, q, v, a, directional, offsets=offsets).reshape(-1, lay.size)
    norms = np.linalg.norm(w, axis=0)
    nonzero = norms > 1e-10 * norms.max()  # numerically zero columns stay zero
    scaled = np.zeros_like(w)
    scaled[:, nonzero] = w[:, nonzero] / norms[nonzero]
    _, r, perm = scipy.linalg.qr(scaled, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = int(np.sum(diag > tol * diag[0]))
    independent = np.sort(perm[:rank])
    dependent = np.setdiff1d(np.arange(lay.size), independent)
    w_i = w[:, independent]
    beta = np.linalg.lstsq(w_i, w[:, dependent], rcond=None)[0] if dependent.size else np.zeros((rank, 0))
    beta[np.abs(beta) < 1e-10] = 0.0
    k = np.zeros((rank, lay.size))
    k[np.arange(rank), independent] = 1.0
    k[:, dependent] = beta
    return BaseParameters(lay, independent, k)
