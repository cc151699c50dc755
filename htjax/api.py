"""The public, batched API: φ_T, ∇φ_T and the free-space test at points of any shape (..., 2).

Inputs are validated in plain Python (shapes, finiteness, the goal in free space) before jit; the
jitted kernels are module-level, so they compile once per (world capacity, batch size) and never
again when obstacles are added (same shapes, new values).
"""

from collections import Counter

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt

from htjax._config import cpu_workers, map_chunks
from htjax.fields import free_margin, model_map, navigation_batch, potential_and_gradient_batch
from htjax.numerics import morton_order
from htjax.world import World

TRACES: Counter = Counter()  # kernel name -> number of traces (= compilations): tests count them


@eqx.filter_jit
def _potential_batch(world, q_goal, qs):
    TRACES["potential"] += 1
    return navigation_batch(world, qs, q_goal)


@eqx.filter_jit
def _value_and_gradient_batch(world, q_goal, qs):
    TRACES["potential_and_gradient"] += 1
    return potential_and_gradient_batch(world, qs, q_goal)


@eqx.filter_jit
def _free_batch(world, qs):
    return jax.vmap(free_margin, in_axes=(None, 0))(world, qs) > 0


@eqx.filter_jit
def _model_batch(world, q_goal, qs):
    return jax.vmap(model_map, in_axes=(None, 0, None))(world, qs, q_goal)


def check_world(world) -> None:
    """ValueError unless ``world`` is an :class:`htjax.World`."""
    if not isinstance(world, World):
        raise ValueError(f"world must be an htjax.World, got {type(world).__name__}")


CHUNK = 2048  # large batches run as chunks of this size: one compiled shape, cache-sized intermediates


def _bucket(n: int) -> int:
    """Batch sizes are padded up to a power of two (64 ≤ size ≤ CHUNK), so few distinct shapes compile."""
    return min(CHUNK, max(64, 1 << max(n - 1, 0).bit_length()))


def run_batched(fn, world, g, pts, *extra, pad=None, spatial=False):
    """Run ``fn(world, g, chunk, *extra)`` on the batch in chunks of one bucketed size, padding with
    ``pad`` (default: the goal ``g``, a free point). ``spatial``: evaluate the points in Morton order
    (:func:`htjax.numerics.morton_order`; results come back in the caller's order), for kernels that skip
    work per tile (:func:`htjax.fields.navigation_batch`).

    Batches above :data:`CHUNK` points are split: the compiled kernel is reused for every chunk, and
    the (chunk, capacity) intermediates stay in cache (measured on office: 6.1k φ+∇φ points/s for one
    131,072-point call, against ~20k/s in 2,048-point chunks). On a CPU the chunk size is chosen so that
    every core gets a chunk, and the chunks run on :func:`cpu_workers` threads.
    """
    n = pts.shape[0]
    order = None
    if spatial and n > 1:
        host = np.asarray(pts)
        order = morton_order(host, host.min(0), host.max(0), xp=np)
        pts = jnp.asarray(host[order])
    m = _bucket(-(-n // cpu_workers()))
    total = max(m, -(-n // m) * m)  # an empty batch still runs one (padding) chunk, for its shapes
    fill = g if pad is None else pad
    padded = jnp.concatenate([pts, jnp.broadcast_to(fill, (total - n, 2))]) if total > n else pts
    leaves, treedef = jax.tree_util.tree_flatten((world, g, extra))
    # the kernel's name and shapes: once compiled for them, every chunk runs at once (map_chunks)
    key = (fn, m, treedef, tuple((np.shape(a), getattr(a, "dtype", None)) for a in leaves))
    outs = map_chunks(lambda c: fn(world, g, c, *extra), [padded[k : k + m] for k in range(0, total, m)],
                      key=key)
    out = outs[0] if len(outs) == 1 else jax.tree_util.tree_map(lambda *a: jnp.concatenate(a), *outs)
    if order is not None:
        inverse = jnp.asarray(np.argsort(order))
        return jax.tree_util.tree_map(lambda a: a[:n][inverse], out)
    return jax.tree_util.tree_map(lambda a: a[:n], out)


def points_array(name: str, q: npt.ArrayLike) -> tuple[jnp.ndarray, tuple[int, ...]]:
    arr = np.asarray(q, dtype=np.float64) if not isinstance(q, jax.Array) else q
    if arr.ndim < 1 or arr.shape[-1] != 2:
        raise ValueError(f"{name} must have shape (..., 2), got shape {tuple(np.shape(arr))}")
    finite = np.isfinite(arr) if isinstance(arr, np.ndarray) else np.asarray(jnp.isfinite(arr))
    if not np.all(finite):  # jax arrays too (NaN rows read as off free space: φ = μ, ∇φ = 0, silently)
        bad = np.argwhere(~finite)[0][:-1]
        raise ValueError(f"{name} must be finite; {name}[{', '.join(map(str, bad))}] = "
                         f"{np.asarray(arr[tuple(bad)])}")
    lead = tuple(arr.shape[:-1])
    return jnp.asarray(arr, jnp.float64).reshape(-1, 2), lead


def _goal(world: World, goal_xy: npt.ArrayLike) -> jnp.ndarray:
    g = np.asarray(goal_xy, dtype=np.float64).reshape(-1)
    if g.shape[0] == 3:  # a pose (x, y, θ): use its position
        g = g[:2]
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise ValueError(f"goal_xy must be a finite (x, y), got goal_xy={goal_xy!r}")
    if not bool(world.is_free_np(g)):
        raise ValueError(f"goal_xy={tuple(g.tolist())} is not in free space (inside an inflated obstacle "
                         "or outside the workspace)")
    return jnp.asarray(g)


def potential(world: World, goal_xy: npt.ArrayLike, q: npt.ArrayLike) -> jax.Array:
    """φ_T(q) ∈ [0, μ) for points q of shape (..., 2) (SPEC §5); μ off free space.

    Args:
        world: the world.
        goal_xy: the goal (x, y) [m], in free space.
        q: query points (..., 2) [m].

    Returns:
        An array of shape (...).
    """
    check_world(world)
    g = _goal(world, goal_xy)
    pts, lead = points_array("q", q)
    return run_batched(_potential_batch, world, g, pts, spatial=True).reshape(lead)


def gradient(world: World, goal_xy: npt.ArrayLike, q: npt.ArrayLike) -> jax.Array:
    """∇φ_T(q) by autodiff, for points q of shape (..., 2); 0 off free space. Shape (..., 2).

    Forward mode (the kernel of :func:`potential_and_gradient`: one jvp per axis of the tiled batch): for a
    2-D input it equals ``jax.grad`` of :func:`htjax.fields.navigation_function` to round-off (tested, rel.
    1e-9) and runs ~12x faster on a CPU (office, 200 x 200 grid, 2026-12-24: 733k against 61k points/s;
    ``benchmarks/bench_field.py`` prints both). ``jax.grad`` of the navigation function works as well.
    """
    check_world(world)
    g = _goal(world, goal_xy)
    pts, lead = points_array("q", q)
    return run_batched(_value_and_gradient_batch, world, g, pts, spatial=True)[1].reshape(lead + (2,))


def potential_and_gradient(world: World, goal_xy: npt.ArrayLike,
                           q: npt.ArrayLike) -> tuple[jax.Array, jax.Array]:
    """(φ_T(q), ∇φ_T(q)) by forward-mode autodiff (faster than :func:`gradient` for 2-D inputs);
    shapes (...) and (..., 2)."""
    check_world(world)
    g = _goal(world, goal_xy)
    pts, lead = points_array("q", q)
    phi, grad = run_batched(_value_and_gradient_batch, world, g, pts, spatial=True)
    return phi.reshape(lead), grad.reshape(lead + (2,))


def is_free(world: World, q: npt.ArrayLike) -> jax.Array:
    """True where q (..., 2) lies inside the (deflated) workspace and outside every (inflated) obstacle."""
    check_world(world)
    pts, lead = points_array("q", q)
    return run_batched(lambda w, g, p: _free_batch(w, p), world, world.ws_center, pts).reshape(lead)


def to_model_space(world: World, goal_xy: npt.ArrayLike, q: npt.ArrayLike) -> jax.Array:
    """Φ_T(q) (eq. [9]): points (..., 2) mapped to the unbounded point world."""
    check_world(world)
    g = _goal(world, goal_xy)
    pts, lead = points_array("q", q)
    return run_batched(_model_batch, world, g, pts).reshape(lead + (2,))
