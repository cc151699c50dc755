"""Turns on float64 in JAX, once, before any array exists (imported by every JAX module of htjax)."""

import jax

jax.config.update("jax_enable_x64", True)


def enable_persistent_cache(path: str | None = None) -> str | None:
    """Turn on JAX's persistent compilation cache (compiled programs kept on disk between runs).

    ``path`` defaults to ``$HTJAX_CACHE_DIR`` or ``~/.cache/htjax/jax``; an empty ``HTJAX_CACHE_DIR``
    disables it, and a cache directory already configured (``JAX_COMPILATION_CACHE_DIR``) is kept.
    Programs that took ≥ 0.5 s to compile are cached. Returns the directory in use, or None.
    """
    import os

    if jax.config.jax_compilation_cache_dir:
        return jax.config.jax_compilation_cache_dir
    if path is None:
        default = os.path.join(os.path.expanduser("~"), ".cache", "htjax", "jax")
        path = os.environ.get("HTJAX_CACHE_DIR", default)
    if not path:
        return None
    os.makedirs(path, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return path


def cpu_workers() -> int:
    """Host threads for running independent chunks of a batch at once: the cores this process may use
    on a CPU backend (``HTJAX_THREADS`` overrides), 1 on an accelerator.

    XLA:CPU runs one elementwise kernel on one core, so a batch split into chunks runs on all cores
    only when the chunks are dispatched from several threads (measured on office, 2 cores: 83k → 164k
    forest→star points/s).
    """
    import os

    env = os.environ.get("HTJAX_THREADS", "").strip()
    if env:
        if not env.isdigit() or int(env) < 1:
            raise ValueError(f"HTJAX_THREADS must be a positive integer, got HTJAX_THREADS={env!r}")
        return int(env)
    if jax.default_backend() != "cpu":
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


_POOL = None  # the thread pool of map_chunks, grown on demand
_POOL_SIZE = 0
_WARM: set = set()  # keys of kernels that map_chunks has compiled on one thread


def map_chunks(call, chunks: list, key=None) -> list:
    """``[call(c) for c in chunks]``, results ready, the chunks spread over :func:`cpu_workers` threads.

    The first chunk runs alone, so that one thread compiles the kernel; JAX releases the GIL while XLA
    runs. With a hashable ``key`` naming the kernel (its shapes), that happens only on the first call
    for the key: later calls run every chunk at once (two chunks on two cores).
    """
    from concurrent.futures import ThreadPoolExecutor

    global _POOL, _POOL_SIZE
    workers = min(cpu_workers(), len(chunks))
    if workers <= 1:
        return [jax.block_until_ready(call(c)) for c in chunks]
    out = []
    if key is None or key not in _WARM:
        out.append(jax.block_until_ready(call(chunks[0])))
        chunks = chunks[1:]
        if key is not None:
            _WARM.add(key)
    if _POOL is None or _POOL_SIZE < workers:
        _POOL, _POOL_SIZE = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="htjax"), workers
    return out + list(_POOL.map(lambda c: jax.block_until_ready(call(c)), chunks))
