"""Figure types the thesis uses: robustness heat maps, polar plots, CoM phase portraits."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["heatmap", "phase_portrait", "polar"]


def heatmap(x, y, values, *, xlabel, ylabel, label, title="", cmap="viridis", vmin=None,
            vmax=None, annotate=True):  # fmt: skip
    """Heat map of ``values[i, j]`` over ``y[i]`` (rows) by ``x[j]`` (columns).

    Typical use: push-recovery success over gait phase (x) by push magnitude (y).
    """
    values = np.asarray(values, float)
    if values.shape != (len(y), len(x)):
        raise ValueError(f"heatmap values shape {values.shape} != (len(y), len(x)) = "
                         f"{(len(y), len(x))}")  # fmt: skip
    fig, ax = plt.subplots(figsize=(1.0 + 0.6 * len(x), 1.0 + 0.45 * len(y)), squeeze=True)
    fig.set_size_inches(max(4.5, fig.get_figwidth()), max(3.5, fig.get_figheight()))
    im = ax.imshow(values, origin="lower", aspect="auto", cmap=cmap, vmin=vmin, vmax=vmax)
    ax.set_xticks(range(len(x)), [f"{v:g}" for v in x])
    ax.set_yticks(range(len(y)), [f"{v:g}" for v in y])
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    if annotate and values.size <= 400:
        for i in range(len(y)):
            for j in range(len(x)):
                ax.text(j, i, f"{values[i, j]:.2g}", ha="center", va="center", fontsize=7,
                        color="w" if im.norm(values[i, j]) < 0.5 else "k")  # fmt: skip
    fig.colorbar(im, ax=ax, label=label)
    return fig


def polar(angles, series: dict, *, label, title=""):
    """Polar plot over push direction: ``series`` maps a legend name to values per angle.

    The curve is closed (the first angle is repeated at the end).
    """
    angles = np.asarray(angles, float)
    order = np.argsort(angles)
    fig, ax = plt.subplots(subplot_kw={"projection": "polar"}, figsize=(5, 5))
    for name, vals in series.items():
        vals = np.asarray(vals, float)[order]
        a = angles[order]
        ax.plot(np.r_[a, a[:1]], np.r_[vals, vals[:1]], marker="o", label=name)
    ax.set_title(title or label)
    ax.set_theta_zero_location("E")
    ax.legend(loc="lower left", bbox_to_anchor=(0.9, 0.9), fontsize=8)
    return fig


def phase_portrait(trajectories, *, axis="sagittal", title=""):
    """CoM phase portraits: ``trajectories`` maps a name to ``(position, velocity)`` arrays."""
    fig, ax = plt.subplots(figsize=(5, 4))
    for name, (pos, vel) in trajectories.items():
        pos, vel = np.asarray(pos), np.asarray(vel)
        ax.plot(pos, vel, lw=1, label=name)
        ax.plot(pos[:1], vel[:1], "o", ms=3, color=ax.lines[-1].get_color())
    ax.set(xlabel=f"{axis} CoM position (m)", ylabel=f"{axis} CoM velocity (m/s)", title=title)
    ax.grid(alpha=0.3)
    if len(trajectories) <= 12:
        ax.legend(fontsize=7)
    return fig
