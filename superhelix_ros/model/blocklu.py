"""One LU factorisation for a matrix and its leading blocks (the truncated Galerkin systems).

For sizes ``n_1 < n_2 < … < n_k = n`` the leading ``n_1 × n_1`` block is factorised with partial
pivoting and each larger block is reached by block elimination,

    A_j = [[A_{j-1}, B], [C, D]],   X = A_{j-1}^{-1} B,   S_j = D - C X   (factorised),

so that ``A_j z = b`` is ``y = A_{j-1}^{-1} b_1``, ``z_2 = S_j^{-1}(b_2 - C y)``,
``z_1 = y - X z_2``. The flops are those of one LU of A (2n³/3), where separate LUs of the
blocks 0.7n, 0.85n and n cost twice as much. Pivoting stays inside each block, which is stable
while every leading block is well conditioned; :meth:`rcond` estimates the reciprocal condition
number of each block (Hager's 1-norm estimator, as LAPACK ``gecon``) so that the caller can
refuse those that are not.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg import lu_factor, lu_solve

__all__ = ["LeadingBlockLU"]

#: Iterations of Hager's estimator (LAPACK uses at most 5).
_HAGER_STEPS = 5


class LeadingBlockLU:
    """Factorisation of the leading blocks of ``A`` of the given increasing ``sizes``."""

    def __init__(self, A: np.ndarray, sizes: Sequence[int]) -> None:
        sizes = sorted(set(int(n) for n in sizes))
        if not sizes or sizes[0] < 1 or sizes[-1] > A.shape[0]:
            raise ValueError(f"block sizes {sizes} do not fit a {A.shape[0]}-row matrix")
        self.sizes = tuple(sizes)
        self._first = lu_factor(A[: sizes[0], : sizes[0]], check_finite=False)
        self._ext: list[tuple[np.ndarray, np.ndarray, tuple]] = []
        self._norms = [np.abs(A[:n, :n]).sum(axis=0).max() for n in sizes]
        for j in range(1, len(sizes)):
            lo, hi = sizes[j - 1], sizes[j]
            X = self._solve(j - 1, A[:lo, lo:hi])
            C = A[lo:hi, :lo]
            S = A[lo:hi, lo:hi] - C @ X
            self._ext.append((X, C, lu_factor(S, check_finite=False)))

    def _solve(self, j: int, b: np.ndarray) -> np.ndarray:
        if j == 0:
            return lu_solve(self._first, b, check_finite=False)
        lo = self.sizes[j - 1]
        X, C, S = self._ext[j - 1]
        y = self._solve(j - 1, b[:lo])
        z2 = lu_solve(S, b[lo:] - C @ y, check_finite=False)
        return np.concatenate([y - X @ z2, z2])

    def _solve_t(self, j: int, b: np.ndarray) -> np.ndarray:
        if j == 0:
            return lu_solve(self._first, b, trans=1, check_finite=False)
        lo = self.sizes[j - 1]
        X, C, S = self._ext[j - 1]
        z2 = lu_solve(S, b[lo:] - X.T @ b[:lo], trans=1, check_finite=False)
        return np.concatenate([self._solve_t(j - 1, b[:lo] - C.T @ z2), z2])

    def solve(self, size: int, b: np.ndarray) -> np.ndarray:
        """``A[:size, :size]⁻¹ b`` for one of the factorised sizes."""
        return self._solve(self.sizes.index(size), b)

    def rcond(self, size: int) -> float:
        """Estimate of ``1 / (‖A_s‖₁ ‖A_s⁻¹‖₁)`` for the leading block of ``size`` (Hager 1984:
        maximise ``‖A⁻¹x‖₁`` over ``‖x‖₁ = 1`` by sign iteration; a lower bound of the true
        norm, usually within a factor 3)."""
        j = self.sizes.index(size)
        x = np.full(size, 1.0 / size)
        est = 0.0
        for _ in range(_HAGER_STEPS):
            y = self._solve(j, x)
            if not np.all(np.isfinite(y)):
                return 0.0
            est = max(est, float(np.abs(y).sum()))
            z = self._solve_t(j, np.where(y >= 0, 1.0, -1.0))
            k = int(np.argmax(np.abs(z)))
            if abs(z[k]) <= z @ x:
                break
            x = np.zeros(size)
            x[k] = 1.0
        norm = self._norms[j]
        return 1.0 / (norm * est) if est > 0 and norm > 0 else 0.0
