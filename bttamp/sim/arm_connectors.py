"""Electrical connectors and ports from primitives, and their procedural variants.

Five categories (thesis §5.6: D-Sub, IEC 60320, BNC; issue 9 adds RJ45 and HDMI). Every
collider is a box or a capsule, so the same geometry runs in MJX. Pins are visual only.

Frames. A *port frame* sits at the centre of the port's mouth on the mounting face, z along
the outward face normal: a plug is inserted along -z. A *plug frame* sits at the centre of the
plug's leading (tip) face, z pointing back towards its handle. At nominal full insertion the
plug frame equals the port frame shifted by ``insert_offset(g)`` along z, and every plug
collider is at least ``g.clearance`` (>= 0.1 mm) from every port collider.

Locks are mechanisms, not scripts:

- ``"tab"`` (RJ45): a spring-loaded lever on a hinge joint carries a catch (a cam ramp with a
  flat shoulder) that snaps behind two lips in the port's latch channel; pull-out is blocked
  by contact until the lever is pressed.
- ``"twist"`` (BNC): two lug capsules on the port post ride in an L-shaped bayonet slot cut in
  the plug's sleeve (a ring of boxes); after a twist of ``TWIST_ANGLE`` the lugs sit behind the
  sleeve's front segments and pull-out is blocked by contact.
- ``"none"`` (D-Sub, IEC, HDMI): friction fit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import mujoco
import numpy as np

__all__ = [
    "CATEGORIES",
    "ConnectorGeometry",
    "MIN_CLEARANCE",
    "TWIST_ANGLE",
    "add_plug",
    "add_port",
    "connector_variants",
    "insert_offset",
]

Category = Literal["dsub", "iec", "bnc", "rj45", "hdmi"]
CATEGORIES: tuple[str, ...] = ("dsub", "iec", "bnc", "rj45", "hdmi")
MIN_CLEARANCE = 1e-4  # m, issue 9: clearance at least 0.1 mm
TWIST_ANGLE = math.pi / 2  # rad, bayonet twist (thesis §5.5: alpha_twist < pi)
LATCH_REST = 0.12  # rad, RJ45 latch lever rest angle (outwards; the joint starts at 0)
SHOULDER_REACH = 0.0005  # m, RJ45 catch shoulder's outer edge beyond the catch centre (lever frame)
_N_SLEEVE = 12  # boxes in a BNC sleeve ring
_BOX = mujoco.mjtGeom.mjGEOM_BOX
_CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
_CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER


@dataclasses.dataclass(frozen=True)
class ConnectorGeometry:
    """One connector variant (all lengths in m).

    Attributes:
      category: one of ``CATEGORIES``.
      name: unique variant name, e.g. ``"dsub_9_c0.6"``.
      rows: rectangular types: plug cross-section as rows ``(width, height)`` stacked in +y from
        the bottom (a stepped trapezoid keys D-Sub, IEC and HDMI); BNC: ``((2 * post_radius,
        post_height),)``.
      depth: engagement length along z.
      clearance: gap per side between plug and port colliders, >= ``MIN_CLEARANCE``.
      chamfer: lead-in on the plug tip (rectangular: stepped inset over ``chamfer`` of length).
      pins: pin count (visual; drives the shell size).
      lock: ``"none"``, ``"tab"`` or ``"twist"``.
      wall: port wall thickness.
    """

    category: str
    name: str
    rows: tuple[tuple[float, float], ...]
    depth: float
    clearance: float
    chamfer: float
    pins: int
    lock: str
    wall: float = 0.003

    def __post_init__(self):
        if self.category not in CATEGORIES:
            raise ValueError(
                f"connector {self.name!r}: category {self.category!r} not in {CATEGORIES}"
            )
        if self.clearance < MIN_CLEARANCE - 1e-12:
            raise ValueError(
                f"connector {self.name!r}: clearance {self.clearance} m < {MIN_CLEARANCE} m"
            )
        if not 0.0 <= self.chamfer < 0.5 * min(min(r) for r in self.rows):
            raise ValueError(f"connector {self.name!r}: chamfer {self.chamfer} m out of range")

    @property
    def width(self) -> float:
        """Largest plug width (x), m."""
        return max(w for w, _ in self.rows)

    @property
    def height(self) -> float:
        """Plug height (y), m."""
        return sum(h for _, h in self.rows)


# Shell sizes by pin count, m (widths from the connector standards, rounded).
_DSUB = {9: (0.0166, 0.0083), 15: (0.0249, 0.0083), 25: (0.0386, 0.0083), 37: (0.0551, 0.0083),
         50: (0.0528, 0.0110)}  # fmt: skip
_IEC = {
    2: (0.0140, 0.0070),
    3: (0.0200, 0.0120),
    4: (0.0245, 0.0160),
    5: (0.0270, 0.0180),
    6: (0.0310, 0.0200),
}  # fmt: skip  (C7, C13, C15-like, C19-like, C21-like)
_HDMI = {
    19: (0.0140, 0.0045),
    20: (0.0160, 0.0050),
    10: (0.0104, 0.0024),
    12: (0.0064, 0.0028),
    29: (0.0210, 0.0047),
}  # fmt: skip  (A, DP-like, C, D, B)
_RJ = {
    4: (0.0078, 0.0066),
    6: (0.0097, 0.0066),
    7: (0.0105, 0.0070),
    8: (0.0117, 0.0070),
    10: (0.0142, 0.0070),
}  # fmt: skip  (4P4C, 6P6C, 7P?, 8P8C, 10P10C)
_BNC = {1: 0.0048, 2: 0.0056, 3: 0.0064, 4: 0.0040, 5: 0.0072}  # post radius (mini..triax)


def _stepped(width: float, height: float, taper: float, narrow_top: bool):
    """Two-row stepped trapezoid: rows (bottom, top); the narrow row is ``taper`` narrower."""
    h = 0.5 * height
    wide, narrow = (width, h), (width - 2 * taper, h)
    return (wide, narrow) if narrow_top else (narrow, wide)


def connector_variants(category: str, n: int = 10, clearance: float = 2e-4) -> list:
    """Procedural variants of one category (pin count x chamfer), deterministic.

    Args:
      category: one of ``CATEGORIES``.
      n: number of variants, 1..10 (5 pin counts x 2 chamfers).
      clearance: per-side gap, m (>= ``MIN_CLEARANCE``).

    Returns:
      list of ``n`` ``ConnectorGeometry``.
    """
    if category not in CATEGORIES:
        raise ValueError(f"unknown connector category {category!r}; known: {CATEGORIES}")
    if not 1 <= n <= 10:
        raise ValueError(f"connector_variants: n={n}, expected 1..10")
    out = []
    table = {"dsub": _DSUB, "iec": _IEC, "hdmi": _HDMI, "rj45": _RJ, "bnc": _BNC}[category]
    for pins, size in table.items():
        for chamfer_frac in (0.06, 0.14):
            if category == "bnc":
                r = size
                rows = ((2 * r, 0.012),)
                g = ConnectorGeometry(category, f"bnc_{pins}_c{chamfer_frac}", rows, 0.012,
                                      clearance, chamfer_frac * r, pins, "twist", wall=0.0015)  # fmt: skip
            else:
                w, h = size
                if category == "rj45":
                    rows = ((w, h),)
                    depth, lock = 0.014, "tab"
                elif category == "dsub":
                    rows, depth, lock = _stepped(w, h, 0.1 * h, narrow_top=False), 0.006, "none"
                elif category == "iec":
                    rows, depth, lock = _stepped(w, h, 0.2 * h, narrow_top=True), 0.010, "none"
                else:
                    rows, depth, lock = _stepped(w, h, 0.15 * h, narrow_top=False), 0.008, "none"
                ch = chamfer_frac * min(min(r) for r in rows)
                g = ConnectorGeometry(category, f"{category}_{pins}_c{chamfer_frac}", rows, depth,
                                      clearance, ch, pins, lock)  # fmt: skip
            out.append(g)
    return out[:n]


def insert_offset(g: ConnectorGeometry) -> float:
    """z of the plug frame in the port frame at nominal full insertion, m."""
    if g.category == "bnc":
        return g.clearance  # sleeve front edge ``clearance`` above the mounting face
    return -g.depth + g.clearance  # tip ``clearance`` above the cavity floor


SOLREF = (0.004, 1.0)  # stiff contacts for gram-scale parts (timeconst >= 2 dt at 2 ms)


def _box(body, name, center, half, rgba, collide=True, quat=None):
    geom = body.add_geom(
        type=_BOX, size=list(half), pos=list(center), rgba=list(rgba), name=name or ""
    )
    geom.solref = list(SOLREF)
    if quat is not None:
        geom.quat = list(quat)
    if not collide:
        geom.contype, geom.conaffinity, geom.group = 0, 0, 2
    return geom


def _row_bounds(g: ConnectorGeometry, grow: float):
    """Rows of the plug section grown by ``grow`` per side: list of (half_width, y0, y1).

    Between rows the boundary moves towards the narrower row by ``grow`` so the grown shape is
    the plug section's Minkowski sum with a square of half-size ``grow`` (centred in y).
    """
    y = -0.5 * g.height
    bounds = []
    for i, (w, h) in enumerate(g.rows):
        y0, y1 = y, y + h
        if i == 0:
            y0 -= grow
        elif g.rows[i - 1][0] > w:
            y0 += grow
        else:
            y0 -= grow
        if i == len(g.rows) - 1:
            y1 += grow
        elif g.rows[i + 1][0] > w:
            y1 -= grow
        else:
            y1 += grow
        bounds.append((0.5 * w + grow, y0, y1))
        y += h
    return bounds


def _tab_channel(g: ConnectorGeometry):
    """RJ45 latch dimensions: (lever half-width, catch half-width, channel height), m."""
    return 0.0015, 0.0030, 0.0040


PORT_FOOT = 0.02  # m, ports stand on a pedestal reaching this far below the mounting face


def add_port(parent: mujoco.MjsBody, g: ConnectorGeometry, prefix: str, pos, quat=(1, 0, 0, 0)):
    """Adds a port (receptacle) body to ``parent``; its frame is the port frame.

    Args:
      parent: body to mount on (static or a module).
      g: the variant.
      prefix: name prefix; the port body is ``prefix`` and its mouth site ``prefix + "_mouth"``.
      pos: (3,) port frame position in ``parent``, m.
      quat: (4,) port frame orientation in ``parent``.

    Returns:
      the new body.
    """
    body = parent.add_body(name=prefix, pos=list(pos), quat=list(quat))
    body.add_site(name=prefix + "_mouth", size=[0.002, 0, 0], rgba=[0, 1, 0, 0.5], group=4)
    col = (0.15, 0.15, 0.17, 1)
    if g.category == "bnc":
        _bnc_port(body, g, prefix, col)
        hx = hy = 0.5 * g.width + 0.006
        z_low = -0.004
    else:
        _rect_port(body, g, prefix, col)
        hx, hy = _port_half_extent(g)
        z_low = -g.depth - g.wall
    # pedestal: the mounting surface sits PORT_FOOT below the face, the port stands on it
    _box(body, f"{prefix}_foot", (0, 0, 0.5 * (z_low - PORT_FOOT)), (hx, hy, 0.5 * (z_low + PORT_FOOT)),
         col)  # fmt: skip
    return body


def _port_half_extent(g):
    """(half x, half y) of a rectangular port's outer walls, m (the y extent is centred)."""
    c, t = g.clearance, g.wall
    rows = _row_bounds(g, c)
    xo = max(hw for hw, _, _ in rows) + t
    y_lo, y_hi = rows[0][1] - t, rows[-1][2] + t + (_tab_channel(g)[2] if g.lock == "tab" else 0)
    return xo, max(-y_lo, y_hi)


def _rect_port(body, g, prefix, col):
    c, t, d = g.clearance, g.wall, g.depth
    rows = _row_bounds(g, c)
    xo = max(hw for hw, _, _ in rows) + t
    y_lo, y_hi = rows[0][1], rows[-1][2]
    if g.lock == "tab":
        _, hc, ch = _tab_channel(g)
        y_hi_cavity = y_hi + ch
    else:
        y_hi_cavity = y_hi
    zc, hz = -0.5 * d, 0.5 * d
    yc, hy = 0.5 * (y_hi_cavity + y_lo), 0.5 * (y_hi_cavity - y_lo) + t
    _box(body, f"{prefix}_floor", (0, yc, -d - 0.5 * t), (xo, hy, 0.5 * t), col)
    _box(body, f"{prefix}_wbot", (0, y_lo - 0.5 * t, zc), (xo, 0.5 * t, hz), col)
    _box(body, f"{prefix}_wtop", (0, y_hi_cavity + 0.5 * t, zc), (xo, 0.5 * t, hz), col)
    for i, (hw, y0, y1) in enumerate(rows):
        if g.lock == "tab" and i == len(rows) - 1:
            _tab_port_side(body, g, prefix, col, hw, y0, y1, xo, zc, hz)
            continue
        for s, side in ((1, "r"), (-1, "l")):
            cx = s * 0.5 * (hw + xo)
            _box(body, f"{prefix}_w{side}{i}", (cx, 0.5 * (y0 + y1), zc),
                 (0.5 * (xo - hw), 0.5 * (y1 - y0), hz), col)  # fmt: skip
    _pins(body, g, prefix, z=-d + 1e-4, length=0.6 * d, zdir=1)


def _tab_port_side(body, g, prefix, col, hw, y0, y1, xo, zc, hz):
    """Side walls of an RJ45 jack plus the latch channel and its two lips."""
    c = g.clearance
    hl, hc, ch = _tab_channel(g)
    y_top = y1 + ch
    for s, side in ((1, "r"), (-1, "l")):
        _box(body, f"{prefix}_w{side}", (s * 0.5 * (hw + xo), 0.5 * (y0 + y1), zc),
             (0.5 * (xo - hw), 0.5 * (y1 - y0), hz), col)  # fmt: skip
        # channel side walls (channel half-width hc + c) above the plug's top face
        _box(body, f"{prefix}_cw{side}", (s * 0.5 * (hc + c + xo), 0.5 * (y1 + y_top), zc),
             (0.5 * (xo - hc - c), 0.5 * (y_top - y1), hz), col)  # fmt: skip
        # lips at the mouth: from the lever gap (hl + c) to the channel wall, outer half of
        # the channel, 2 mm deep
        lip_y0 = y1 + 0.0022
        _box(body, f"{prefix}_lip{side}", (s * 0.5 * (hl + c + hc + c), 0.5 * (lip_y0 + y_top),
             -0.001), (0.5 * (hc - hl), 0.5 * (y_top - lip_y0), 0.001), col)  # fmt: skip


def _bnc_port(body, g, prefix, col):
    r = 0.5 * g.rows[0][0]
    h = g.rows[0][1]
    body.add_geom(type=_CAPSULE, name=f"{prefix}_post", size=[r, 0.5 * (h - r)],
                  pos=[0, 0, 0.5 * (h - r)], rgba=list(col), solref=list(SOLREF))  # fmt: skip
    _box(body, f"{prefix}_base", (0, 0, -0.002), (r + 0.006, r + 0.006, 0.002), col)
    rl, ll, zl = _bnc_lug(g)
    for k, a in enumerate((0.0, math.pi)):
        u = np.array([math.cos(a), math.sin(a), 0.0])
        p0, p1 = (r - rl) * u + [0, 0, zl], (r + ll) * u + [0, 0, zl]
        body.add_geom(type=_CAPSULE, name=f"{prefix}_lug{k}", fromto=[*p0, *p1], size=[rl, 0, 0],
                      rgba=[0.8, 0.7, 0.2, 1], solref=list(SOLREF))  # fmt: skip
    _pins(body, g, prefix, z=h - 0.001, length=0.002, zdir=1)


def _bnc_lug(g):
    """Lug (radius, radial length beyond the post, height above the face), m."""
    return 0.0006, 0.0012, 0.004


def _pins(body, g, prefix, z, length, zdir):
    """Visual pins laid out in rows inside the section."""
    n = g.pins
    rows = 2 if n > 8 and g.category != "bnc" else 1
    per = math.ceil(n / rows)
    w = 0.8 * (g.width if g.category != "bnc" else 0.3 * g.width)
    for k in range(n):
        i, j = divmod(k, per)
        x = (j + 0.5) / per * w - 0.5 * w + (0.25 * w / per if i else 0.0)
        y = (i - 0.5 * (rows - 1)) * 0.35 * g.height if g.category != "bnc" else 0.0
        body.add_geom(type=_CYLINDER, size=[min(4e-4, 0.3 * w / per), 0.5 * length, 0],
                      pos=[x, y, z + zdir * 0.5 * length], rgba=[0.85, 0.7, 0.2, 1],
                      contype=0, conaffinity=0, group=2)  # fmt: skip


def add_plug(parent: mujoco.MjsBody, g: ConnectorGeometry, prefix: str, pos, quat=(1, 0, 0, 0)):
    """Adds a free plug body (with handle and lock) to ``parent`` (normally the world).

    Args:
      parent: parent body; a free joint ``prefix + "_free"`` is added.
      g: the variant.
      prefix: plug body name; sites ``prefix + "_tip"`` and ``prefix + "_grasp"``.
      pos, quat: initial plug frame pose in ``parent``.

    Returns:
      the new body.
    """
    body = parent.add_body(name=prefix, pos=list(pos), quat=list(quat))
    body.add_freejoint(name=prefix + "_free")
    body.add_site(name=prefix + "_tip", size=[0.002, 0, 0], rgba=[1, 0, 0, 0.5], group=4)
    col = {"dsub": (0.7, 0.7, 0.75, 1), "iec": (0.1, 0.1, 0.1, 1), "bnc": (0.75, 0.75, 0.8, 1),
           "rj45": (0.8, 0.85, 0.9, 1), "hdmi": (0.2, 0.2, 0.2, 1)}[g.category]  # fmt: skip
    if g.category == "bnc":
        top = _bnc_plug(body, g, prefix, col)
    else:
        top = _rect_plug(body, g, prefix, col)
    # handle (boot) above the shell, sized for the 2F-85
    hw = max(0.5 * g.width + 0.003, 0.008)
    if g.category == "bnc":
        hh = hw
    elif g.lock == "tab":
        hh = 0.5 * g.height  # flush with the top face so the latch lever stands proud
    else:
        hh = max(0.5 * g.height + 0.002, 0.006)
    _box(body, f"{prefix}_handle", (0, 0, top + 0.012), (hw, hh, 0.012), col).mass = 0.03
    body.add_site(name=prefix + "_grasp", pos=[0, 0, top + 0.012], size=[0.002, 0, 0], group=4)
    return body


def _rect_plug(body, g, prefix, col):
    rows = _row_bounds(g, 0.0)
    ch = g.chamfer
    length = g.depth + 0.004  # protrudes 4 mm above the mounting face when inserted
    for i, (hw, y0, y1) in enumerate(rows):
        # leading section inset by the chamfer (stepped lead-in), then the full section
        inset0 = ch if i == 0 else 0.0
        inset1 = ch if i == len(rows) - 1 else 0.0
        _box(body, f"{prefix}_tip{i}", (0, 0.5 * (y0 + inset0 + y1 - inset1), 0.5 * ch),
             (hw - ch, 0.5 * (y1 - y0 - inset0 - inset1), 0.5 * ch), col)  # fmt: skip
        _box(body, f"{prefix}_s{i}", (0, 0.5 * (y0 + y1), 0.5 * (ch + length)),
             (hw, 0.5 * (y1 - y0), 0.5 * (length - ch)), col)  # fmt: skip
    if g.lock == "tab":
        _tab_lever(body, g, prefix, rows[-1][2], length)
    _pins(body, g, prefix, z=0.0, length=1e-4, zdir=1)
    return length


def _tab_lever(body, g, prefix, y_top, length):
    """RJ45 latch: lever on a spring hinge at the plug's top face, with a wide catch."""
    hl, hc, ch = _tab_channel(g)
    c = g.clearance
    t = 0.0006  # lever half-thickness
    rest = LATCH_REST
    lever = body.add_body(name=f"{prefix}_tab", pos=[0, y_top, 0.002])
    # joint angles in the spec's unit: a bare MjSpec() compiles hinge ranges in degrees (MJCF
    # default), which pinned the lever at 0.12 deg (folded) and let the plug out under 2 N
    u = math.degrees(1.0) if body.compiler.degree else 1.0
    lever.add_joint(name=f"{prefix}_latch", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[-1, 0, 0],
                    range=[-0.02 * u, rest * u], stiffness=0.05, springref=(rest + 0.15) * u,
                    damping=1e-3, armature=5e-5)  # fmt: skip
    lz = length + 0.002  # lever reaches above the mounting face (the press point)
    _box(lever, f"{prefix}_lever", (0, t + 1e-4, 0.5 * lz), (hl - c, t, 0.5 * lz),
         (0.3, 0.5, 0.8, 1)).mass = 0.002  # fmt: skip
    # catch: wider than the lip gap; top face tilted so pull-out self-locks, bottom cams in
    zc = g.depth - c - 0.00502  # catch top 0.3 mm below the lips at full insertion
    yc = 2 * t + 0.0003
    _box(lever, f"{prefix}_catch", (0, yc, zc), (hc - c, 0.0004, 0.0006),
         (0.3, 0.5, 0.8, 1), quat=_quat_x(0.5))  # fmt: skip
    # shoulder on the catch: a flat top level with the catch's (0.72 mm above its centre) out to
    # ``SHOULDER_REACH`` beyond the catch centre. The rotated catch alone reaches its top only
    # 0.06 mm outward of its centre, where the steep outer face begins: at rest it overlapped
    # the lips by 0.21 mm, and a plug 0.2 mm off centre in its clearance (a friction grasp on
    # the arm) met the lips on that face, which cams the lever in (measured: the plug crept
    # out at 10 N). The shoulder's top (normal tilted outward by the lever's angle a) gives a
    # lever moment N (r_y cos a - r_z sin a) > 0 outward, onto the stop, for any plug offset
    # within the clearance. Its outer edge stays inward of the catch's outermost corner, so the
    # catch's bottom ramp still cams it past the lips and a pressed lever still clears them.
    top = 0.00072
    _box(lever, f"{prefix}_shoulder", (0, yc + 0.5 * (SHOULDER_REACH - 0.0003), zc + top - 0.00026),
         (hc - c, 0.5 * (SHOULDER_REACH + 0.0003), 0.00026), (0.3, 0.5, 0.8, 1))  # fmt: skip
    lever.add_site(name=f"{prefix}_press", pos=[0, 2 * t, lz], size=[0.001, 0, 0], group=4)
    return lever


def _quat_x(a):
    return (math.cos(0.5 * a), math.sin(0.5 * a), 0.0, 0.0)


def _bnc_plug(body, g, prefix, col):
    """Sleeve ring with an L bayonet slot, plus the roof that bottoms out on the post."""
    r = 0.5 * g.rows[0][0]
    h = g.rows[0][1]
    c, t = g.clearance, g.wall
    rl, _, zl = _bnc_lug(g)
    zl = zl - c  # lug height in the plug frame at full insertion
    band0, band1 = zl - rl - c - 2e-4, zl + rl + c + 2e-4
    n = _N_SLEEVE
    half_tan = (r + c) * math.tan(math.pi / n)
    slot = {0, n // 2}
    band_open = {
        (k - j) % n for k in slot for j in range(int(round(TWIST_ANGLE / (2 * math.pi / n))) + 1)
    }
    for k in range(n):
        a = 2 * math.pi * k / n
        q = (math.cos(0.5 * a), 0.0, 0.0, math.sin(0.5 * a))
        pieces = [(0.0, h)]
        if k in slot:
            pieces = [(band1, h)]
        elif k in band_open:
            pieces = [(0.0, band0), (band1, h)]
        for j, (z0, z1) in enumerate(pieces):
            rc = r + c + 0.5 * t
            _box(body, f"{prefix}_sl{k}_{j}", (rc * math.cos(a), rc * math.sin(a), 0.5 * (z0 + z1)),
                 (0.5 * t, half_tan + 0.5 * t * math.tan(math.pi / n) + 2e-5, 0.5 * (z1 - z0)),
                 col, quat=q)  # fmt: skip
    # roof: bottoms out on the post top (capsule top at h above the face)
    _box(body, f"{prefix}_roof", (0, 0, h + 0.5 * t), (r + c + t, r + c + t, 0.5 * t), col)
    return h + t
