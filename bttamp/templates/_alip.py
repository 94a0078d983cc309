"""Angular-momentum linear inverted pendulum (ALIP) footstep planning (thesis §4.2, eq. 4.1-4.8).

State per axis: CoM position relative to the stance contact and the angular momentum about that
contact (Gong and Grizzle 2021). For a point mass at constant height h, L = r x m v gives
L^y = m h v^x and L^x = -m h v^y, so the sagittal pair (x_c, L^y) obeys eq. 4.1 directly and the
lateral pair obeys it with Ltilde = -L^x:

    d/dt [x_c, L^y] = [[0, 1/(m h)], [m g, 0]] [x_c, L^y]                          (eq. 4.1)

2D helpers pair position axes with "momentum aligned with position": Lp = (L^y, -L^x), which is
L rotated by -90 deg, so Lp rotates with the ground frame like a vector (used for turning).

Sign conventions (one throughout): `com_rel_foot` = CoM minus foot; the thesis's p_foot in eq. 4.4,
4.5 and 4.8 is this quantity for the next foot ("the position of the center of mass relative to
the swing foot"). Footstep functions return `foot_rel_com` = foot minus CoM = -p_foot, the target
of a swing-foot controller. Eq. 4.7's difference p_foot - p_st is foot-minus-foot (it follows
from L about a point, L^y_P = m[(z - P_z) v_x - (x - P_x) v_z]).

Units: m kg, h m, g m/s^2, L kg m^2/s, T s.
"""

import jax.numpy as jnp

from bttamp.templates._stance import LEFT

GRAVITY = 9.81


def alip_omega(h, g=GRAVITY):
    """omega_l = sqrt(g / h), 1/s (eq. 4.2)."""
    return jnp.sqrt(g / h)


def alip_dynamics(x_c, L, m, h, g=GRAVITY):
    """Time derivative (x_c', L') of eq. 4.1 (sagittal form; lateral with Ltilde = -L^x)."""
    return L / (m * h), m * g * x_c  # eq. 4.1


def alip_propagate(x_c, L, dt, m, h, g=GRAVITY):
    """Closed-form ALIP propagation over dt (eq. 4.2). Returns (x_c(t + dt), L(t + dt))."""
    w = alip_omega(h, g)
    c, s = jnp.cosh(w * dt), jnp.sinh(w * dt)
    return c * x_c + s * L / (m * h * w), m * h * w * s * x_c + c * L  # eq. 4.2


def momentum_transfer(L_minus, m, v_z=0.0, foot_new_minus_old=0.0):
    """Angular momentum about the new contact just after the switch (eq. 4.3, eq. 4.7).

    L^y(T_k^+) = L^y(T_k^-) + m v_z (p_foot^x - p_st^x) with p_foot - p_st the new foot minus the
    old foot (eq. 4.7); v_z = 0 gives the transfer law L(T_k^+) = L(T_k^-) (eq. 4.3). For the
    lateral axis use Ltilde = -L^x and the lateral foot difference.
    """
    return L_minus + m * v_z * foot_new_minus_old  # eq. 4.7 (eq. 4.3 when v_z = 0)


def end_of_step_momentum(com_rel_foot_plus, L_plus, T, m, h, g=GRAVITY):
    """L(T_{k+1}^-) = m h w sinh(w T) p_foot + cosh(w T) L(T_k^+) (eq. 4.4, with eq. 4.3)."""
    w = alip_omega(h, g)
    return m * h * w * jnp.sinh(w * T) * com_rel_foot_plus + jnp.cosh(w * T) * L_plus  # eq. 4.4


def foot_placement(L_end, L_des, T, m, h, g=GRAVITY):
    """Foot position relative to the CoM at touchdown for the desired end-of-next-step momentum.

    p_foot = (L^d(T_{k+1}^-) - cosh(w T) L(T_k^-)) / (m h w sinh(w T))   (eq. 4.5), p_foot being the
    CoM relative to the new foot; returns foot_rel_com = -p_foot.

    Args: L_end: predicted momentum at the end of the current step L(T_k^-) (alip_propagate).
      L_des: desired L(T_{k+1}^-). T: duration of the next step, s.
    """
    w = alip_omega(h, g)
    p = (L_des - jnp.cosh(w * T) * L_end) / (m * h * w * jnp.sinh(w * T))  # eq. 4.5
    return -p


def foot_placement_vz(L_end, L_des, T, v_z, com_rel_stance, m, h, g=GRAVITY):
    """Eq. 4.5 corrected for a vertical CoM velocity v_z at the switch (eq. 4.7-4.8).

    p_foot = [L^d - (L(T_k^-) + m v_z p_st) cosh(w T)] / [m (h w sinh(w T) - v_z cosh(w T))]
    (eq. 4.8) with p_foot and p_st the CoM relative to the new and the current stance foot. This is
    eq. 4.4 with eq. 4.7's L(T_k^+). Returns foot_rel_com = -p_foot.

    Args: v_z: CoM vertical velocity at T_k^-, m/s. com_rel_stance: CoM minus current stance foot
      at T_k^-, m. Others as foot_placement.
    """
    w = alip_omega(h, g)
    c, s = jnp.cosh(w * T), jnp.sinh(w * T)
    den = m * (h * w * s - v_z * c)
    p = L_des / den - (L_end + m * v_z * com_rel_stance) * c / den  # eq. 4.8
    return -p


def lateral_momentum_desired(width, T, stance_next, m, h, g=GRAVITY):
    """Desired L^x at the end of the next step for step width W (eq. 4.6), sign by stance leg.

    L^{x,d} = +- (1/2) m h W w sinh(w T) / (1 + cosh(w T)) = +- (1/2) m h W w tanh(w T / 2): the
    period-one lateral LIP orbit, whose CoM is at the midline at each switch. `stance_next` is the
    stance leg of the step that ends at T_{k+1} (the current swing leg): LEFT gives '+' (at the end
    of a left stance the CoM moves toward -y, so L^x = -m h v^y > 0), RIGHT gives '-'.
    """
    w = alip_omega(h, g)
    sign = jnp.where(jnp.asarray(stance_next) == LEFT, 1.0, -1.0)
    return sign * 0.5 * m * h * width * w * jnp.sinh(w * T) / (1.0 + jnp.cosh(w * T))  # eq. 4.6


def sagittal_momentum_desired(v_avg, T, m, h, g=GRAVITY):
    """L^{y,d} at the end of a step of the period-one orbit with mean speed v_avg (step v_avg T).

    x_c(t) = A sinh(w (t - T/2)) with x_c(T) = v_avg T / 2 gives L = m h w (v_avg T / 2) coth(w T / 2),
    which tends to m h v_avg for small w T.
    """
    w = alip_omega(h, g)
    return m * h * w * 0.5 * v_avg * T / jnp.tanh(0.5 * w * T)


def _rot(yaw):
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    return jnp.stack([jnp.stack([c, -s], -1), jnp.stack([s, c], -1)], -2)


def momentum_aligned(L_xy):
    """Lp = (L^y, -L^x) from (L^x, L^y): the momentum paired with the (x, y) position axes."""
    return jnp.stack([L_xy[..., 1], -L_xy[..., 0]], axis=-1)


def footstep_2d(com_rel_stance, L_xy, t_remaining, T, L_des_xy, heading, m, h, g=GRAVITY):
    """2D ALIP footstep with turning: desired momenta are given in the heading frame (§4.2).

    Propagates both axes to the end of the current step (eq. 4.2), transfers the momentum (eq. 4.3),
    rotates into the frame yawed by `heading` (the LIP is invariant under yaw), applies eq. 4.5 per
    axis there and rotates the footstep back.

    Args:
      com_rel_stance: (2,) CoM minus stance contact (x, y) in the world, m.
      L_xy: (2,) angular momentum (L^x, L^y) about the stance contact, world, kg m^2/s.
      t_remaining: time to the end of the current step, s. T: next step duration, s.
      L_des_xy: (2,) desired (L^x, L^y) at the end of the next step, heading frame.
      heading: yaw of the desired frame, rad.
    Returns: (2,) foot minus CoM at touchdown, world, m.
    """
    lp = momentum_aligned(L_xy)
    _, lp_end = alip_propagate(com_rel_stance, lp, t_remaining, m, h, g)  # eq. 4.2
    r = _rot(heading)
    lp_end_h = jnp.einsum("...ji,...j->...i", r, lp_end)  # world -> heading frame
    lp_des = momentum_aligned(L_des_xy)
    foot_h = foot_placement(lp_end_h, lp_des, T, m, h, g)  # eq. 4.5 per axis, eq. 4.3 transfer
    return jnp.einsum("...ij,...j->...i", r, foot_h)
