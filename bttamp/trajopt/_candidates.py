"""Candidate keyframe transitions for the gait library (thesis §3.3.6, §3.5).

A candidate is one entry of the synthesizer's TO-feasibility table
``feasible[cs, cl, f, ns, nl, l, w]`` (bttamp.synthesis, module ``_keyframe``): from the apex
keyframe (sagittal cell cs, lateral cell cl, stance f) with step-length class l and step-width
class w to the next apex cells (ns, nl). Its OWS boundary conditions come from the keyframe
transition map T_SE of ``bttamp.templates`` (definitions 3.3.2-3.3.3, "width" mode):

- start keyframe: the centres of cells cs and cl (lateral in the stance frame, turned into the
  world frame with ``stance_sign``);
- foot placement: ``lengths[l]`` ahead and ``widths[w]`` to the swing-leg side (a negative width
  is a crossed-leg step);
- end keyframe: the sagittal centre of ns and the lateral apex state that the PIPM reaches with
  that foot placement and the switch timing of §3.3.1 - "for each (r_s^c, r_l^c, r_s^n) the
  phase-space planning found the next allowable r_l^n" (§3.5); nl is the cell holding it.

Families (§3.5): ``crossed`` - (r_s^c, r_l^c, r_s^n) over the non-zero-velocity cells of each
axis (9 x 9 x 9 = 729 for 3 positions x 4 velocities) at one (length, crossed width) class;
``wide`` - the nominal sagittal cell, the zero-velocity lateral cells ("the bottom three zero'd
Riemannian partitions") and every width class (3 x 3 = 9).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from bttamp.trajopt._cassie_model import LEGS
from bttamp.trajopt._ows import Keyframe, Transition

__all__ = ["Candidate", "CandidateSpec", "make_candidates", "crossed_leg_cells", "wide_step_cells"]

G = 9.81


class Candidate(NamedTuple):
    """One candidate OWS transition and its place in the TO-feasibility table."""

    family: str  # "crossed", "wide" or a custom name
    index: tuple[int, int, int, int, int, int, int]  # (cs, cl, f, ns, nl, l, w)
    transition: Transition  # OWS boundary conditions (world-aligned, stance-foot relative)
    tse_reason: str  # "" if T_SE has the transition; otherwise why not (no TO solve then)


@dataclasses.dataclass(frozen=True)
class CandidateSpec:
    """Partitions and step classes of the keyframe abstraction used for the candidates.

    The partitions are those of ``bttamp.templates.sagittal_partition`` / ``lateral_partition``;
    the lateral nominal offset is the periodic gait's (``periodic_gait``) at the medium step.
    """

    apex_height: float = 0.89  # m, CoM height of the keyframes (PIPM omega = sqrt(g / h))
    v_apex: float = 0.5  # m/s, nominal sagittal apex speed
    sag_pos_margin: float = 0.04  # m, sagittal position cell width
    sag_vel_margin: float = 0.1  # m/s, sagittal velocity cell width
    lat_pos_margin: float = 0.02  # m
    lat_vel_margin: float = 0.12  # m/s
    n_pos: int = 3
    n_vel: int = 4
    step_lengths: tuple[float, ...] = (0.15, 0.30, 0.45)  # m, classes small, medium, large
    step_widths: tuple[float, ...] = (-0.05, 0.25, 0.35)  # m; < 0: crossed legs
    nominal_width: float = 0.25  # m, steady-gait foot-to-foot width for the lateral offset

    @property
    def cells(self) -> int:
        return self.n_pos * self.n_vel

    def partitions(self):
        """(sagittal, lateral) ``PartitionSpec`` of ``bttamp.templates``."""
        from bttamp.templates import lateral_partition, periodic_gait, sagittal_partition

        omega = float(np.sqrt(G / self.apex_height))
        l_mid = self.step_lengths[len(self.step_lengths) // 2]
        offset = float(periodic_gait(omega, self.v_apex, l_mid, self.nominal_width).lateral_offset)
        sag = sagittal_partition(
            omega, self.v_apex, self.sag_pos_margin, self.sag_vel_margin, self.n_pos, self.n_vel
        )
        lat = lateral_partition(
            omega, offset, self.lat_pos_margin, self.lat_vel_margin, self.n_pos, self.n_vel
        )
        return sag, lat

    def crossed_lateral_partition(self):
        """The lateral partition with ``n_vel - 1`` mirrored velocity classes toward the
        stance foot (``lateral_partition(symmetric=True)``): crossed-leg pushes live there, and
        the table's lateral partition lumps them all into its 'zero' class."""
        from bttamp.templates import lateral_partition

        _, lat = self.partitions()
        return lateral_partition(
            lat.omega, lat.nominal_delta, self.lat_pos_margin, self.lat_vel_margin,
            self.n_pos, self.n_vel, symmetric=True,
        )  # fmt: skip


def _moving(spec: CandidateSpec) -> list[int]:
    return [c for c in range(spec.cells) if c % spec.n_vel != 0]


def crossed_leg_cells(spec: CandidateSpec, stance: int = 0, length: int = 1, width: int = 0):
    """(cs, cl, f, ns, l, w) of the crossed-leg family (9 x 9 x 9 for 3 x 4 cells).

    cl indexes ``spec.crossed_lateral_partition()`` (velocity toward the stance foot: a push
    toward the stance leg, thesis §3.3.2, needs the crossed step); cs, ns the sagittal cells
    of non-zero velocity.
    """
    mv = _moving(spec)
    nv = 2 * spec.n_vel - 1
    toward = [p * nv + v for p in range(spec.n_pos) for v in range(spec.n_vel - 1)]
    return [(cs, cl, stance, ns, length, width) for cs in mv for cl in toward for ns in mv]


def wide_step_cells(spec: CandidateSpec, stance: int = 0, length: int = 1):
    """(cs, cl, f, ns, l, w) of the wide-step family: nominal sagittal cell, zero-velocity
    lateral cells, every width class but a crossed one (3 x 3 for 3 x 4 cells)."""
    z = spec.n_pos // 2
    nominal = z * spec.n_vel + spec.n_vel // 2
    zero_lat = [p * spec.n_vel for p in range(spec.n_pos)]
    widths = [w for w, x in enumerate(spec.step_widths) if x > 0]
    return [(nominal, cl, stance, nominal, length, w) for cl in zero_lat for w in widths]


def make_candidates(
    spec: CandidateSpec, cells, family: str, crossed_lateral: bool = False
) -> list[Candidate]:
    """Candidates for ``cells``, a list of (cs, cl, f, ns, l, w), via T_SE (module docstring).

    With ``crossed_lateral`` the lateral cell cl indexes ``spec.crossed_lateral_partition()``.
    The table index's cl and nl are always the cells of the table's lateral partition
    (``spec.partitions()``) holding the start and end lateral states.
    """
    import jax
    import jax.numpy as jnp

    from bttamp.templates import Action, cell_centre, cell_of, stance_sign, transition
    from bttamp.templates import Keyframe as KF

    if not cells:
        return []
    sag, lat_tab = spec.partitions()
    lat = spec.crossed_lateral_partition() if crossed_lateral else lat_tab
    c = np.asarray(cells, dtype=np.int32)
    for col, name, hi in ((0, "cs", spec.cells), (1, "cl", lat.n_cells), (2, "f", 2),
                          (3, "ns", spec.cells), (4, "l", len(spec.step_lengths)),
                          (5, "w", len(spec.step_widths))):  # fmt: skip
        bad = (c[:, col] < 0) | (c[:, col] >= hi)
        if bad.any():
            raise ValueError(f"candidate cells ({family}): {name} out of [0, {hi}) in row "
                             f"{int(np.argmax(bad))}: {cells[int(np.argmax(bad))]}")  # fmt: skip
    lengths, widths = jnp.asarray(spec.step_lengths), jnp.asarray(spec.step_widths)

    @jax.jit
    def tse(c):
        k = KF(c[:, 0], c[:, 1], c[:, 2])
        a = Action(c[:, 3], jnp.zeros_like(c[:, 3]), c[:, 4], c[:, 5])
        tr = jax.vmap(lambda k, a: transition(sag, lat, lengths, widths, k, a))(k, a)
        dx0, vx0 = cell_centre(sag, k.sagittal)
        dl0, vl0 = cell_centre(lat, k.lateral)
        dx1, vx1 = cell_centre(sag, c[:, 3])
        cl_tab = cell_of(lat_tab, dl0, vl0)
        nl_tab = cell_of(lat_tab, tr.lateral_delta, tr.lateral_v)
        return tr, dx0, vx0, dl0, vl0, dx1, vx1, stance_sign(k.stance), cl_tab, nl_tab

    tr, dx0, vx0, dl0, vl0, dx1, vx1, s, cl_tab, nl_tab = jax.tree.map(
        np.asarray, tse(jnp.asarray(c))
    )
    out = []
    for i, row in enumerate(cells):
        cs, cl, f, ns, ln, w = (int(x) for x in row)
        si = float(s[i])
        reason = "" if bool(tr.feasible[i]) else "T_SE: no sagittal contact switch (§3.3.1)"
        cl, nl = int(cl_tab[i]), int(nl_tab[i])
        t = Transition(
            start=Keyframe(
                (float(dx0[i]), si * float(dl0[i])), (float(vx0[i]), si * float(vl0[i]))
            ),
            end=Keyframe(
                (float(dx1[i]), -si * float(tr.lateral_delta[i])),
                (float(vx1[i]), -si * float(tr.lateral_v[i])),
            ),
            step=(float(spec.step_lengths[ln]), si * float(spec.step_widths[w])),
            stance=LEGS[f],
        )
        out.append(Candidate(family, (cs, cl, f, ns, nl, ln, w), t, reason))
    return out
