"""The ``htjax`` command-line interface: one sub-command (verb) per job.

Each verb lives next to the concept it runs and exposes ``add_parser(subparsers)``;
this module only collects them. The planning verbs (``ltl``, ``plan``) never import jax.
"""

import argparse
import sys
from pathlib import Path


def _verbs():
    # Imported lazily so that ``htjax ltl`` does not pay for importing jax.
    from htjax import cli_field, cli_rollout, cli_run, cli_sense, cli_tree, cli_tune
    from htjax.planning import cli as planning_cli

    return [cli_field, cli_rollout, cli_run, cli_sense, cli_tree, cli_tune, planning_cli]


def goal_pose(sc, goal) -> tuple[float, float, float]:
    """The verbs' goal pose: ``--goal X Y THETA`` when given, else the scenario's first region (its centre and
    default heading); ValueError when the scenario has no regions and no goal was given."""
    if goal is not None:
        return tuple(float(v) for v in goal)
    if not sc.regions:
        raise ValueError(f"scenario {sc.name} has no regions: give --goal X Y THETA")
    reg = next(iter(sc.regions.values()))
    return (float(reg.center[0]), float(reg.center[1]), float(reg.theta))


def emit_json(summary: dict, path: str | None) -> None:
    """Print a verb's summary as indented JSON, and write it to ``path`` too when one is given."""
    import json

    text = json.dumps(summary, indent=2)
    print(text)
    if path:
        with open(path, "w") as fh:
            fh.write(text + "\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every verb registered."""
    parser = argparse.ArgumentParser(
        prog="htjax",
        description="Harmonic trees in JAX: navigation functions, oriented fields, LTL task planning.",
    )
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    for module in _verbs():
        module.add_parser(sub)
    return parser


OUTPUT_FLAGS = ("out", "npz", "json", "animate")  # the verbs' output files


def check_output_paths(args) -> None:
    """ValueError, before any work, for an output file (``--out``, ``--npz``, ``--json``, ``--animate``) whose
    folder does not exist or that names a folder: the verbs wrote it only at the end."""
    for flag in OUTPUT_FLAGS:
        path = getattr(args, flag, None)
        if path is None:
            continue
        p = Path(path)
        if p.is_dir():
            raise ValueError(f"--{flag} {str(path)!r} is a folder; give a file name")
        if not p.parent.is_dir():
            raise ValueError(f"--{flag} {str(path)!r}: no folder {str(p.parent)!r} to write it in")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``htjax`` script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.func.__module__.startswith("htjax.planning"):  # the JAX verbs: compile once per machine
        from htjax._config import enable_persistent_cache

        enable_persistent_cache()
    try:
        check_output_paths(args)
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, KeyError) as err:  # user errors: one clear line, no trace
        print(f"htjax {args.verb}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
