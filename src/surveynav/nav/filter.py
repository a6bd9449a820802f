"""The error-state Kalman filter: covariance propagation, gated Joseph-form updates, history.

Kumagai et al. (2002) Fig. 4 steps 4-7 (gain, estimate, covariance update, covariance
propagation). The filter holds only the covariance P: in closed loop the error estimate is zero
before every update (the previous estimate has been fed back into the INS and the sensor
estimates), so an update returns ``dx = K y`` for the engine to feed back. States can be made
inactive (the ``previous`` strategy's per-mode state sets): their rows and columns of P are kept
at zero, so they receive no gain and no process noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .states import N_STATES


@dataclass(frozen=True, slots=True)
class Block:
    """One measurement block: innovation ``y`` (m,), Jacobian ``H`` (m, 18), noise ``R`` (m, m)."""

    y: np.ndarray
    H: np.ndarray
    R: np.ndarray
    kind: str  # "gnss", "vms" or "zupt": which counters it goes to


@dataclass(frozen=True, slots=True)
class FilterStep:
    """What a backward (RTS) pass needs from one covariance step ``t_prev -> t`` and its updates.

    Closed loop: the estimate is fed back after the updates of every step, so the prior
    estimate is always zero. With ``x_post[k]`` the correction applied at step k (zero without
    updates) and ``nav`` the state after it, the smoothed error relative to ``nav[k]`` is::

        C_k   = P_post[k] Phi[k+1]^T P_prior[k+1]^-1
        ds[N] = 0
        ds[k] = C_k (x_post[k+1] + ds[k+1])
        Ps[k] = P_post[k] + C_k (Ps[k+1] - P_prior[k+1]) C_k^T,   Ps[N] = P_post[N]

    and the smoothed state is ``nav[k]`` corrected by ``ds[k]`` with
    :func:`surveynav.nav.error_model.correct_nav` (nav part) and ``sensors[k] + ds[k][9:]``.
    Where ``reset`` is set (``previous`` strategy re-initialized P) the chain is broken: start a
    new backward pass there.
    """

    t: float  # GPS s, end of the step (time of the updates, if any)
    t_prev: float  # GPS s, start of the step
    phi: np.ndarray  # (18, 18) transition over the step
    q: np.ndarray  # (18, 18) discrete process noise over the step
    p_prior: np.ndarray  # (18, 18) P at t before the updates
    p_post: np.ndarray  # (18, 18) P at t after the updates
    x_post: np.ndarray  # (18,) error estimate after the updates, before feedback
    nav: object  # NavState copy after feedback at t (surveynav.nav.strapdown.NavState)
    sensors: np.ndarray  # (9,) applied estimates after feedback: eps_a, eps_s, eps_p, b (3), d (3)
    reset: bool = False  # P was re-initialized at this step (previous strategy)


def inv_small(s: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric positive-definite innovation covariance; closed form for 3x3 (the
    VMS and DGPS blocks), where numpy's LAPACK call costs ten times the arithmetic."""
    if s.shape[0] != 3:
        return np.linalg.inv(s)
    (a, b, c), (_, d, e), (_, _, f) = s.tolist()
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * A + b * B + c * C
    D, E, F = a * f - c * c, b * c - a * e, a * d - b * b
    return np.array([[A, B, C], [B, D, E], [C, E, F]]) / det


def chi2_thresholds(probability: float, max_dim: int = 12) -> list[float]:
    """Chi-square quantiles ``[0, q(1), ..., q(max_dim)]`` for innovation gating.

    ``2 gammaincinv(m/2, p)`` is how ``scipy.stats.chi2.ppf`` computes them (the same floats,
    checked in the tests), without importing ``scipy.stats`` (~0.6 s at every start-up); for
    the default gate probability they are these floats, without importing ``scipy.special``
    either (0.15-0.25 s of every ``surveynav process``)."""
    if probability == _DEFAULT_GATE and max_dim <= len(_DEFAULT_THRESHOLDS):
        return [0.0, *_DEFAULT_THRESHOLDS[:max_dim]]
    from scipy.special import gammaincinv

    return [0.0] + [float(2.0 * gammaincinv(m / 2.0, probability)) for m in range(1, max_dim + 1)]


# chi2_thresholds(0.9999)[1:]: EngineConfig.gate_probability's default, computed as above with
# scipy 1.17 (tests/nav/test_filter.py compares them with scipy.stats.chi2.ppf to the bit)
_DEFAULT_GATE = 0.9999
_DEFAULT_THRESHOLDS = (15.136705226623606, 18.420680743952584, 21.107513466160444,
                       23.512742444991076, 25.74483195905612, 27.85634123601417,
                       29.87750390922517, 31.827628001262585, 33.719948438964906,
                       35.564013941952396, 37.366986437997284, 39.13440388194981)


class ErrorStateFilter:
    """Covariance and update machinery for the 18 Kumagai 2002 error states."""

    def __init__(self, p0_diag, gate_probability: float) -> None:
        self.P = np.diag(np.asarray(p0_diag, dtype=float))
        self.active = np.ones(N_STATES, dtype=bool)
        self._some_inactive = False
        self._unsym = 0
        self.thresholds = chi2_thresholds(gate_probability)

    def reset(self, p0_diag, active=None) -> None:
        """Re-initialize P to ``diag(p0_diag)``, zero for inactive states (``previous`` strategy)."""
        self.active = np.ones(N_STATES, dtype=bool) if active is None else np.asarray(active, bool)
        self._some_inactive = not self.active.all()
        self.P = np.diag(np.where(self.active, np.asarray(p0_diag, dtype=float), 0.0))

    def set_active(self, active) -> None:
        """Change the state set without re-initializing: dropped states lose their covariance."""
        self.active = np.asarray(active, bool)
        self._some_inactive = not self.active.all()
        off = ~self.active
        self.P[off, :] = 0.0
        self.P[:, off] = 0.0

    def propagate(self, phi: np.ndarray, qd: np.ndarray) -> None:
        """``P <- Phi P Phi^T + Qd`` (Kumagai 2002 Fig. 4 step 7), inactive states kept at zero."""
        P = phi @ self.P @ phi.T
        P += qd
        if self._some_inactive:
            off = ~self.active
            P[off, :] = 0.0
            P[:, off] = 0.0
        self._unsym += 1
        if self._unsym >= 50:  # Phi P Phi^T keeps symmetry to round-off; updates re-symmetrize
            P = 0.5 * (P + P.T)
            self._unsym = 0
        self.P = P

    def nis(self, block: Block) -> float:
        """Normalized innovation squared ``y^T (H P H^T + R)^-1 y`` of one block."""
        s = block.H @ self.P @ block.H.T + block.R
        return float(block.y @ np.linalg.solve(s, block.y))

    def gate(self, block: Block) -> tuple[bool, float]:
        """(accepted, NIS): the block passes if its NIS is below the chi-square quantile."""
        value = self.nis(block)
        return value <= self._threshold(block.y.size), value

    def _threshold(self, m: int) -> float:
        return self.thresholds[min(m, len(self.thresholds) - 1)]

    def gated_update(self, blocks: list[Block]) -> tuple[np.ndarray | None, list[tuple[bool, float]]]:
        """Gate each block on its own NIS, then one stacked update with the accepted ones.

        Kumagai 2002 eqs. (18)-(21) stack the DGPS and VMS rows; gating block by block keeps one
        bad DGPS fix from taking the VMS rows with it. Returns (dx or None, [(accepted, NIS)]).
        """
        P = self.P
        results, kept = [], []
        for b in blocks:
            pht = P @ b.H.T
            s = b.H @ pht
            s += b.R
            s_inv = inv_small(s)
            value = float(b.y @ (s_inv @ b.y))
            ok = value <= self._threshold(b.y.size)
            results.append((ok, value))
            if ok:
                kept.append((b, pht, s, s_inv))
        if not kept:
            return None, results
        if len(kept) == 1:
            b, pht, s, s_inv = kept[0]
            return self._apply(b.y, pht @ s_inv, pht, s), results
        return self.update([k[0] for k in kept]), results

    def update(self, blocks: list[Block]) -> np.ndarray:
        """Stacked update with all blocks at once (Kumagai 2002 eqs. (18)-(21)); returns dx (18,).

        Joseph form ``P = (I - K H) P (I - K H)^T + K R K^T``, then symmetrized, which keeps P
        positive semi-definite whatever the round-off in K.
        """
        if len(blocks) == 1:
            y, H, R = blocks[0].y, blocks[0].H, blocks[0].R
        else:
            y = np.concatenate([b.y for b in blocks])
            H = np.vstack([b.H for b in blocks])
            m = y.size
            R = np.zeros((m, m))
            i = 0
            for b in blocks:
                n = b.y.size
                R[i:i + n, i:i + n] = b.R
                i += n
        pht = self.P @ H.T
        s = H @ pht + R
        return self._apply(y, pht @ inv_small(s), pht, s)

    def _apply(self, y, K, pht, s) -> np.ndarray:
        """Joseph form ``(I - K H) P (I - K H)^T + K R K^T``, evaluated as its exact expansion
        ``P - K (P H^T)^T - (P H^T) K^T + K S K^T`` with ``S = H P H^T + R`` (valid for any gain,
        like the product form; 18 x m products instead of 18 x 18 ones), then symmetrized."""
        P = self.P
        kpt = K @ pht.T
        ks = K @ s
        P = P - kpt
        P -= kpt.T
        P += ks @ K.T
        P += P.T
        P *= 0.5
        self.P = P
        self._unsym = 0
        return K @ y

    def sigma(self, idx) -> np.ndarray:
        """1-sigma of the listed states."""
        return np.sqrt(np.maximum(np.diag(self.P)[idx], 0.0))
