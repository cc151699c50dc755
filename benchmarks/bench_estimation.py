"""The estimate mode's cost (SPEC §11): the Levenberg–Marquardt fit kernel and the online mapper.

Three measurements, each on two cores by default:

* ``kernel``: one call of the batched LM kernel (``htjax.estimation._fit_batch``, one chunk of
  :data:`htjax.estimation.CHUNK` starts, :data:`htjax.estimation.N_ITER` steps each) on a cluster of a wall
  seen from 0.6 m: milliseconds per chunk and LM starts per second, the compile time apart (its free
  samples all sit at the sensor, so the free-space term is inactive: the kernel's cost is the same);
* ``fit``: :func:`htjax.estimation.fit_squircles` of the clusters of one lidar scan (12 starts each), per
  scan;
* ``mapper``: :meth:`htjax.estimation.Mapper.update` along a drive through ``office`` (scans every 0.25 m
  on a straight line, as the mission's 2 Hz fits see it at 0.5 m/s), per scan, with the tracks it ends with.

The estimate missions spent most of their time here (office seed 1, 2026-12-21: 118 s of a 248 s run in
484 fit calls); since Mapper._assign (2026-12-22) a third (office seed 0: 38 s of a 126 s run in 281 fit
calls). Prints a table and writes JSON:

    .venv/bin/python benchmarks/bench_estimation.py --json bench_estimation.json
"""

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from htjax import estimation as E
from htjax.lidar import Obstacles, scan
from htjax.scenario import load_scenario


def _wall_scan(sc):
    """A scan of office's walls from a pose 0.6 m off one, and its clusters."""
    obs = Obstacles.from_squircles(list(sc.obstacles), sc.workspace)
    s = scan(obs, (3.2, 0.4, np.pi))
    return s, E.cluster_scan(s, sc.workspace, E.EstimationConfig())


def bench_kernel(clusters, origin, repeats: int) -> dict:
    cfg = E.EstimationConfig()
    pts = max(clusters, key=len)
    starts = E._starts(pts, origin, cfg.min_width / 2)
    u0 = np.concatenate([starts] * (-(-E.CHUNK // len(starts))))[: E.CHUNK]
    p = E._thin(pts, E.MAX_POINTS)
    rows = np.zeros((E.CHUNK, 2, E.MAX_POINTS))
    rows[:, :, : len(p)] = p.T
    mask = np.zeros((E.CHUNK, E.MAX_POINTS))
    mask[:, : len(p)] = 1.0
    free = np.broadcast_to(origin[:, None], (E.CHUNK, 2, E.MAX_FREE)).copy()
    fmask = np.ones((E.CHUNK, E.MAX_FREE))
    a_max = np.full(E.CHUNK, E._max_half(p, cfg))
    args = [jnp.asarray(a) for a in (u0, rows, mask, free, fmask, a_max)]
    extra = (cfg.min_width / 2, cfg.free_weight, cfg.size_weight)
    t = time.perf_counter()
    jax.block_until_ready(E._fit_batch(*args, *extra))
    compile_s = time.perf_counter() - t
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(E._fit_batch(*args, *extra))
        times.append(time.perf_counter() - t)
    ms = 1000 * float(np.median(times))
    return dict(chunk=E.CHUNK, n_iter=E.N_ITER, points=len(p), compile_s=compile_s, ms_per_chunk=ms,
                ms_per_chunk_min=1000 * float(np.min(times)), starts_per_s=E.CHUNK / (ms / 1000))


def bench_fit(s, clusters, repeats: int) -> dict:
    free = E.free_samples(s)
    origin = np.asarray(s.pose[:2])
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = E.fit_squircles(clusters, [free] * len(clusters), [origin] * len(clusters))
        times.append(time.perf_counter() - t)
    ms = 1000 * float(np.median(times))
    return dict(clusters=len(clusters), accepted=int(sum(e.accepted for e in out)), ms_per_scan=ms,
                ms_per_cluster=ms / len(clusters))


def bench_mapper(sc, n_scans: int) -> dict:
    obs = Obstacles.from_squircles(list(sc.obstacles), sc.workspace)
    mapper = E.Mapper(workspace=sc.workspace)
    xs = np.linspace(3.2, 3.2 - 0.25 * (n_scans - 1), n_scans)
    times = []
    for x in xs:
        pose = (float(x), 0.4, np.pi)
        t = time.perf_counter()
        mapper.update(scan(obs, pose), keep_free=[(pose[0], pose[1], 0.15)])
        times.append(time.perf_counter() - t)
    return dict(scans=n_scans, tracks=len(mapper.tracks), ms_per_scan=1000 * float(np.mean(times)),
                ms_per_scan_max=1000 * float(np.max(times)), total_s=float(np.sum(times)))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--scans", type=int, default=12, help="scans of the mapper drive (0.25 m apart)")
    ap.add_argument("--json", default=None, help="write the results here")
    a = ap.parse_args(argv)
    sc = load_scenario("office")
    s, clusters = _wall_scan(sc)
    out = dict(backend=jax.default_backend(), devices=len(jax.local_devices()),
               kernel=bench_kernel(clusters, np.asarray(s.pose[:2]), a.repeats),
               fit=bench_fit(s, clusters, max(1, a.repeats // 3)),
               mapper=bench_mapper(sc, a.scans))
    k, f, m = out["kernel"], out["fit"], out["mapper"]
    print(f"{'measurement':<34}{'value':>12}")
    print(f"{'LM kernel, ms per chunk of ' + str(k['chunk']):<34}{k['ms_per_chunk']:>12.1f}")
    print(f"{'LM kernel, starts per second':<34}{k['starts_per_s']:>12.0f}")
    print(f"{'LM kernel, compile [s]':<34}{k['compile_s']:>12.1f}")
    print(f"{'fit_squircles, ms per scan':<34}{f['ms_per_scan']:>12.1f}  ({f['clusters']} clusters)")
    print(f"{'Mapper.update, ms per scan':<34}{m['ms_per_scan']:>12.1f}  (max {m['ms_per_scan_max']:.0f}, "
          f"{m['tracks']} tracks)")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == "__main__":
    main()
