"""Figures: obstacles, regions, contours of φ and streamlines of −∇φ (matplotlib, Agg backend)."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402


def draw_world(ax, world, regions=None, raw: bool = True) -> None:
    """Draw the workspace outline, obstacles (raw in grey, inflated outline dashed) and regions."""
    ws = world.raw_workspace() if raw else world.workspace()
    b = ws.boundary(400)
    ax.plot(*np.vstack([b, b[:1]]).T, color="k", lw=1.5)
    raws = world.raw_obstacles()
    for o, oi in zip(raws, world.obstacles(), strict=True):
        ax.add_patch(Polygon(o.boundary(160), closed=True, fc="0.55", ec="0.3", lw=0.8))
        bi = oi.boundary(160)
        ax.plot(*np.vstack([bi, bi[:1]]).T, color="0.3", lw=0.5, ls="--")
    for name, reg in (regions or {}).items():
        ax.add_patch(Circle(reg.center, reg.radius, fc=(0.2, 0.6, 1.0, 0.35), ec="tab:blue"))
        ax.text(*reg.center, name, ha="center", va="center", fontsize=8)
    ax.set_aspect("equal")
    lo, hi = b.min(axis=0), b.max(axis=0)
    ax.set_xlim(lo[0] - 0.1, hi[0] + 0.1)
    ax.set_ylim(lo[1] - 0.1, hi[1] + 0.1)


def plot_field(path, world, x, y, phi, grad, goal, regions=None, title: str = "") -> None:
    """Save a figure of φ contours and −∇φ streamlines over the grid (x, y) to ``path``."""
    fig, ax = plt.subplots(figsize=(9, 9 * (y[-1] - y[0]) / (x[-1] - x[0]) + 0.6))
    levels = np.concatenate([np.linspace(0, 0.9, 19), [0.95, 0.98, 0.99, 0.995, 0.999, 0.9999, 1.0]])
    cs = ax.contourf(x, y, np.ma.masked_invalid(phi), levels=levels, cmap="viridis", alpha=0.85)
    fig.colorbar(cs, ax=ax, shrink=0.8, label="φ")
    u, v = -grad[..., 0], -grad[..., 1]
    norm = np.hypot(u, v)
    ok = np.isfinite(norm) & (norm > 0)
    un = np.where(ok, u / np.where(ok, norm, 1), 0.0)
    vn = np.where(ok, v / np.where(ok, norm, 1), 0.0)
    ax.streamplot(x, y, un, vn, color="w", density=1.6, linewidth=0.5, arrowsize=0.6)
    draw_world(ax, world, regions)
    ax.plot(*goal[:2], marker="*", color="r", ms=14)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
