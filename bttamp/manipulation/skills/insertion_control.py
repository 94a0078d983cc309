"""The bench under the parallel force/position controller (thesis eq. 5.6-5.9).

``InsertionPlant`` holds one ``InsertionBench``, the active ``Command`` and a low-pass
filtered F/T wrench. Every physics step it evaluates

    pi_cmd = K_px (x_d - x) + K_pf (lambda_d - lambda_hat) + v_ff          (5.6, 5.8, 5.9)

with ``manipulation.compliance_twist`` (K_dx = K_df = 0: the stiff servo supplies the damping;
lambda_hat is the tared, filtered reading, G(q) = 0 because the plug's weight is tared at a
fixed orientation), clips it to the speed limits and integrates it into the servo reference
(``speedj``).
"""

from __future__ import annotations

import numpy as np

from bttamp.manipulation import ComplianceGains, compliance_twist
from bttamp.manipulation.skills.insertion_phases import Command, Obs, hold

__all__ = ["InsertionPlant"]

_Z = np.zeros(6)


class InsertionPlant:
    """Bench + compliance controller.

    Args:
      bench: ``InsertionBench``.
      tau_filter: s, time constant of the F/T low-pass filter.
      v_max: (linear m/s, angular rad/s) twist limits.
    """

    def __init__(self, bench, tau_filter: float = 0.005, v_max=(0.05, 2.0)):
        self.bench = bench
        bench.tare()
        self.alpha = bench.dt / (tau_filter + bench.dt)
        self.lam = np.zeros(6)
        self.v_max = np.r_[np.full(3, v_max[0]), np.full(3, v_max[1])]
        self.command: Command = hold(bench.pose())

    @property
    def time(self) -> float:
        return self.bench.time

    def obs(self) -> Obs:
        return Obs(self.bench.time, self.bench.pose(), self.lam.copy(), self.bench.depth())

    def step(self, n: int = 1) -> None:
        """``n`` physics steps under the current command."""
        b, c = self.bench, self.command
        for _ in range(n):
            x = b.pose()
            gains = ComplianceGains(c.kp_x, _Z, c.kp_f, _Z)
            e = c.x_d - x
            pi = compliance_twist(gains, e, _Z, c.lam_d, self.lam, _Z, _Z) + c.v_ff
            b.command_velocity(np.clip(pi, -self.v_max, self.v_max))
            b.press_tab(c.press)
            b.step()
            self.lam += self.alpha * (b.wrench() - self.lam)
