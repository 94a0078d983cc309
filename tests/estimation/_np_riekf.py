"""A float64 NumPy RIEKF written from eq. 4.18-4.31 independently of bttamp.estimation.

Unlike the JAX filter it keeps a variable-size state the way Hartley et al.'s C++ does: X is the
full (5+K)x(5+K) matrix of eq. 4.18, contact columns are appended on touch-down and deleted on
lift-off, and every exponential is a generic matrix exponential of a Lie-algebra matrix
(``expm`` below: scaling and squaring of a 20-term Taylor series, float64; no Rodrigues, no
closed-form Jacobians, no nilpotency shortcut). scipy.linalg.expm would do the same but costs
~30 ms a call on the shared 2-core machine (its threading), 300 times numpy's.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import block_diag

G = np.array([0.0, 0.0, -9.81])


def expm(M, terms=20):
    """Matrix exponential by scaling and squaring a Taylor series (accurate to ~1e-15 here)."""
    s = max(0, int(np.ceil(np.log2(max(np.abs(M).sum(1).max(), 1e-300)))) + 1)
    A = M / 2.0**s
    E, term = np.eye(len(M)), np.eye(len(M))
    for k in range(1, terms):
        term = term @ A / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def hat(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def twist(xi):
    """The (5+K)x(5+K) Lie-algebra matrix of xi = [phi, rho_v, rho_p, rho_d...]."""
    m = len(xi) // 3 - 1
    X = np.zeros((3 + m, 3 + m))
    X[:3, :3] = hat(xi[:3])
    X[:3, 3:] = xi[3:].reshape(m, 3).T
    return X


class NumpyRiekf:
    """Right-invariant EKF with contacts keyed by slot id (host-side, float64)."""

    def __init__(self, R, v, p, bias, P_core, noise):
        self.X = np.eye(5)
        self.X[:3, :3], self.X[:3, 3], self.X[:3, 4] = R, v, p
        self.bias = np.array(bias, float)
        self.P = np.array(P_core, float)  # order [phi, v, p, (d...), bw, ba]
        self.slots: list[int] = []  # slot id of each contact column, in column order
        self.noise = noise

    @property
    def n(self):
        return self.P.shape[0]

    def _adjoint(self):
        R = self.X[:3, :3]
        m = self.X.shape[0] - 3
        Ad = np.zeros((3 + 3 * m, 3 + 3 * m))
        Ad[:3, :3] = R
        for i in range(m):
            s = slice(3 + 3 * i, 6 + 3 * i)
            Ad[s, :3] = hat(self.X[:3, 3 + i]) @ R
            Ad[s, s] = R
        return Ad

    def propagate(self, dt, gyro, accel, foot_rot):
        nz = self.noise
        w, a = gyro - self.bias[:3], accel - self.bias[3:]
        R, v, p = self.X[:3, :3].copy(), self.X[:3, 3].copy(), self.X[:3, 4].copy()
        # Covariance first, at the prior estimate (eq. 4.22-4.24).
        n, m = self.n, self.X.shape[0] - 3
        A = np.zeros((n, n))
        A[0:3, n - 6 : n - 3] = -R
        A[3:6, 0:3] = hat(G)
        A[6:9, 3:6] = np.eye(3)
        for i in range(m):
            A[3 + 3 * i : 6 + 3 * i, n - 6 : n - 3] = -hat(self.X[:3, 3 + i]) @ R
        A[3:6, n - 3 :] = -R
        Phi = expm(A * dt)
        Qc = [nz.gyro**2 * np.eye(3), nz.accel**2 * np.eye(3), np.zeros((3, 3))]
        Qc += [nz.contact**2 * foot_rot[s] @ foot_rot[s].T for s in self.slots]
        Qc += [nz.gyro_bias**2 * np.eye(3), nz.accel_bias**2 * np.eye(3)]
        Gm = block_diag(self._adjoint(), np.eye(6))
        self.P = Phi @ (self.P + Gm @ block_diag(*Qc) @ Gm.T * dt) @ Phi.T
        self.P = 0.5 * (self.P + self.P.T)
        # Mean: exact solution for constant (w, a) from expm of a 5x5 algebra element.
        M = np.zeros((5, 5))
        M[:3, :3], M[:3, 3], M[3, 4] = hat(w) * dt, a * dt, dt
        E = expm(M)
        self.X[:3, :3] = R @ E[:3, :3]
        self.X[:3, 3] = v + R @ E[:3, 3] + G * dt
        self.X[:3, 4] = p + v * dt + R @ E[:3, 4] + 0.5 * G * dt**2

    def remove(self, slot):
        i = self.slots.index(slot)
        col, row = 5 + i, 9 + 3 * i
        self.X = np.delete(np.delete(self.X, col, 0), col, 1)
        keep = np.r_[0:row, row + 3 : self.n]
        self.P = self.P[np.ix_(keep, keep)]
        self.slots.pop(i)

    def correct(self, slots, foot_pos, foot_cov):
        if not slots:
            return
        n, size = self.n, self.X.shape[0]
        R = self.X[:3, :3]
        H, Z, N = [], [], []
        for s in slots:
            i = self.slots.index(s)
            Y = np.zeros(size)
            Y[:3], Y[4], Y[5 + i] = foot_pos[s], 1.0, -1.0  # eq. 4.25
            Z.append((self.X @ Y)[:3])  # Pi X_bar Y
            h = np.zeros((3, n))
            h[:, 6:9], h[:, 9 + 3 * i : 12 + 3 * i] = -np.eye(3), np.eye(3)  # eq. 4.26
            H.append(h)
            N.append(R @ foot_cov[s] @ R.T)  # eq. 4.27
        H, Z, N = np.vstack(H), np.concatenate(Z), block_diag(*N)
        S = H @ self.P @ H.T + N
        K = self.P @ H.T @ np.linalg.inv(S)
        delta = K @ Z
        self.X = expm(twist(delta[: n - 6])) @ self.X  # eq. 4.30
        self.bias = self.bias + delta[n - 6 :]
        IKH = np.eye(n) - K @ H
        self.P = IKH @ self.P @ IKH.T + K @ N @ K.T  # eq. 4.31
        self.P = 0.5 * (self.P + self.P.T)

    def add(self, slot, foot_pos, foot_cov):
        R, p = self.X[:3, :3], self.X[:3, 4]
        size, n = self.X.shape[0], self.n
        X = np.eye(size + 1)
        X[:size, :size] = self.X
        X[:3, size] = p + R @ foot_pos
        self.X = X
        row = n - 6  # new d block goes before the biases
        F = np.zeros((n + 3, n))
        F[:row, :row] = np.eye(row)
        F[row : row + 3, 6:9] = np.eye(3)
        F[row + 3 :, row:] = np.eye(6)
        Gn = np.zeros((n + 3, 3))
        Gn[row : row + 3] = R
        self.P = F @ self.P @ F.T + Gn @ foot_cov @ Gn.T
        self.slots.append(slot)

    def step(self, dt, gyro, accel, contact, foot_pos, foot_rot, foot_cov):
        self.propagate(dt, gyro, accel, foot_rot)
        for s in list(self.slots):
            if not contact[s]:
                self.remove(s)
        self.correct([s for s in self.slots if contact[s]], foot_pos, foot_cov)
        for s in range(len(contact)):
            if contact[s] and s not in self.slots:
                self.add(s, foot_pos[s], foot_cov[s])

    def slot_P(self, num_slots):
        """P laid out in the JAX filter's fixed-slot order (inactive slots: unit, uncoupled)."""
        n_fixed = 3 * num_slots + 15
        idx = np.full(self.n, -1)
        idx[:9] = np.arange(9)
        for i, s in enumerate(self.slots):
            idx[9 + 3 * i : 12 + 3 * i] = np.arange(9 + 3 * s, 12 + 3 * s)
        idx[self.n - 6 :] = np.arange(n_fixed - 6, n_fixed)
        out = np.eye(n_fixed)
        out[np.ix_(idx, idx)] = self.P
        return out

    def slot_d(self, num_slots):
        d = np.full((num_slots, 3), np.nan)
        for i, s in enumerate(self.slots):
            d[s] = self.X[:3, 5 + i]
        return d
