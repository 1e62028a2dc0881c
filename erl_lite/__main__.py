"""The command line: ``python -m erl_lite run ALGO ENV --steps N --seed S --out DIR [--flags]``.

Every hyperparameter of ``erl.train`` is a flag: ``batch_size`` is ``--batch-size``,
``hidden_sizes`` is ``--hidden-sizes 256 256``, a boolean is ``--autotune-alpha`` /
``--no-autotune-alpha``. Re-running the same command resumes an interrupted run and does
nothing for a finished one.
"""

from __future__ import annotations

import argparse
import sys
import typing

from .rundir import CheckpointError
from .session import EvalConfig, NonFiniteLossError
from .train import ALGORITHMS, config_fields, train


def hyperparameter_flags() -> dict[str, typing.Any]:
    """Every hyperparameter of every algorithm with its annotation (the union: one --help)."""
    flags: dict[str, typing.Any] = {}
    for spec in ALGORITHMS.values():
        flags.update(config_fields(spec.config))
    flags.update(config_fields(EvalConfig))
    return flags


def add_flag(group: argparse._ArgumentGroup, name: str, annotation: typing.Any) -> None:
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    base = args[0] if typing.get_origin(annotation) is not tuple and args else annotation
    flag = "--" + name.replace("_", "-")
    if typing.get_origin(base) is tuple:
        group.add_argument(flag, dest=name, type=int, nargs="+", default=None, metavar="N")
    elif base is bool:
        group.add_argument(flag, dest=name, action=argparse.BooleanOptionalAction, default=None)
    else:
        group.add_argument(flag, dest=name, type=base, default=None, metavar=base.__name__.upper())


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m erl_lite", description="Train and evaluate the book's agents.")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="train one algorithm on one env, writing a run directory")
    run.add_argument("algo", help=f"one of: {', '.join(ALGORITHMS)}")
    run.add_argument("env", help="a Gymnasium id, e.g. Pendulum-v1 or Hopper-v5")
    run.add_argument("--steps", type=int, required=True, help="environment-step budget (the warm-up counts)")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--out", default=None, help="run directory (default: runs/ALGO-ENV-seedS)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    group = run.add_argument_group("hyperparameters (defaults: ALGORITHMS.md; see each agent's docstring)")
    for name, annotation in hyperparameter_flags().items():
        add_flag(group, name, annotation)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    overrides = {name: getattr(args, name) for name in hyperparameter_flags() if getattr(args, name) is not None}
    out = args.out or f"runs/{args.algo}-{args.env}-seed{args.seed}"
    try:
        run = train(args.algo, args.env, steps=args.steps, seed=args.seed, out=out, progress=not args.no_progress, **overrides)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except (NonFiniteLossError, CheckpointError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"{args.algo} on {args.env}, seed {args.seed}: run directory {run.out}")
    print(run.curve.to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
