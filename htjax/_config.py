"""Turns on float64 in JAX, once, before any array exists (imported by every JAX module of htjax)."""

import jax

jax.config.update("jax_enable_x64", True)
