"""What the baseline scripts share besides the tasks: arguments, seeding, progress and rows.

- :func:`parse_args`: argparse from a dataclass whose fields carry docstrings (the help text),
  inherited fields included, so a script's ``Args`` can extend a shared one;
- :func:`seed_everything`: Python's, NumPy's and torch's global generators and torch's threads;
- :func:`progress_callback`: a tqdm bar as an SB3 callback (SB3's own needs ``rich``) that also
  counts how many training episodes succeeded;
- :func:`save_model`: an SB3 model saved atomically;
- :func:`quiet_logger`: an SB3 model's logger that writes no folder (SB3's default leaves an
  empty ``SB3-<date>`` folder in the temp dir on every ``learn``);
- :func:`command_line`, :func:`as_json_args`, :func:`write_row`: what a result row records;
- :func:`result_settings`, :func:`row_id`, :func:`rows_file_of`: scratch by default. A script
  appends its row to ``runs/sb3/sb3.rows.jsonl`` (gitignored) unless ``--publish`` sends it to
  the committed ``leaderboards/sb3.rows.jsonl``, and the row's id names every setting that
  changes its result (all the script's arguments but where files go and how progress
  shows), so a 256-step smoke run can never share an id, or a leaderboard line, with the
  published 100 000-step one.

Nothing here imports torch or SB3 at module level.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import types
import typing
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from hal_learn.runner import append_row

__all__ = [
    "parse_args",
    "seed_everything",
    "progress_callback",
    "save_model",
    "quiet_logger",
    "command_line",
    "write_row",
    "as_json_args",
    "SCRATCH_DIR",
    "SCRATCH_ROWS",
    "PUBLISHED_DIR",
    "PUBLISHED_ROWS",
    "NON_RESULT_SETTINGS",
    "REPLICATE_SETTINGS",
    "result_settings",
    "row_id",
    "rows_file_of",
]

#: Where the scripts write by default: models, rewards and rows (gitignored, like cleanrl's runs/).
SCRATCH_DIR = "runs/sb3"
SCRATCH_ROWS = "runs/sb3/sb3.rows.jsonl"
#: The committed leaderboard: written only with ``--publish``.
PUBLISHED_DIR = "leaderboards"
PUBLISHED_ROWS = "leaderboards/sb3.rows.jsonl"
#: Row kwargs that never change a result: where files go, how progress shows, the command line.
NON_RESULT_SETTINGS = frozenset({"out_dir", "rows_file", "progress", "publish", "command"})
#: Settings a leaderboard line averages over (independent replicates of the same experiment).
REPLICATE_SETTINGS = frozenset({"run", "seed"})


def parse_args(cls: type, argv: Sequence[str] | None = None, *, description: str | None = None) -> Any:
    """Build an argparse parser from a dataclass (field docstrings as help) and parse argv.

    Booleans become ``--flag/--no-flag``; ``Literal`` fields get ``choices``; field names with
    underscores are spelled with dashes on the command line.
    """
    hints = typing.get_type_hints(cls, include_extras=False)
    docs = _field_docs(cls)
    parser = argparse.ArgumentParser(description=description or (cls.__doc__ or "").strip().splitlines()[0])
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        flag = "--" + f.name.replace("_", "-")
        help_ = docs.get(f.name, "")
        default = f.default
        origin = typing.get_origin(tp)
        if tp is bool:
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=help_)
        elif origin is typing.Literal:
            choices = typing.get_args(tp)
            parser.add_argument(flag, type=type(choices[0]), choices=choices, default=default, help=help_)
        elif origin in (typing.Union, types.UnionType):
            inner = [a for a in typing.get_args(tp) if a is not type(None)][0]
            parser.add_argument(flag, type=inner, default=default, help=help_)
        else:
            parser.add_argument(flag, type=tp, default=default, help=help_)
    ns = parser.parse_args(argv)
    return cls(**{f.name: getattr(ns, f.name) for f in dataclasses.fields(cls)})


def _field_docs(cls: type) -> dict[str, str]:
    """Field docstrings (the string literal right under each field) read from the source of
    ``cls`` and of the dataclasses it extends (a subclass's docstring wins)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if dataclasses.is_dataclass(klass):
            docs.update(_own_field_docs(klass))
    return docs


def _own_field_docs(cls: type) -> dict[str, str]:
    import ast
    import inspect
    import textwrap

    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        return {}
    body = tree.body[0].body
    docs = {}
    for a, b in zip(body, body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name):
            if isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str):
                docs[a.target.id] = " ".join(b.value.value.split())
    return docs


def seed_everything(seed: int, threads: int = 1) -> None:
    """Seed Python's, NumPy's and torch's global generators and set torch's CPU threads.

    SB3 seeds its own generators from ``seed=`` too; these cover what it does not (torch's
    initialisation of the networks, any library drawing from the global NumPy state).
    """
    import random

    import numpy as np
    import torch

    torch.set_num_threads(int(threads))
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def progress_callback(
    total_steps: int, enabled: bool = True, success: Callable[[dict], bool] | None = None
) -> Any:
    """A tqdm progress bar over env steps as an SB3 callback (SB3's own needs ``rich``).

    It also counts training episodes and how many succeeded: ``success(info)`` of the last
    step's info, by default "ended by termination (the goal), not by the time limit".
    """
    judge = success or (lambda info: not info.get("TimeLimit.truncated", False))
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm.auto import tqdm

    class _Tqdm(BaseCallback):
        episodes = 0
        successes = 0

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total_steps, unit="step", disable=not enabled, file=sys.stderr, mininterval=1.0)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            for done, info in zip(self.locals.get("dones", ()), self.locals.get("infos", ())):
                if done:
                    self.episodes += 1
                    self.successes += int(bool(judge(info)))
                    if enabled and self.episodes % 20 == 0:
                        self.bar.set_postfix(episodes=self.episodes, reached=f"{self.successes / self.episodes:.0%}")
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

        def summary(self) -> dict:
            return {
                "train_episodes": int(self.episodes),
                "train_success_rate": round(self.successes / self.episodes, 4) if self.episodes else 0.0,
            }

    return _Tqdm()


def quiet_logger(model: Any) -> Any:
    """Give an SB3 model a logger with no folder (stdout only if the model is verbose); returns it.

    Without one, ``learn`` calls ``stable_baselines3.common.logger.configure(None, ...)``, which
    creates ``<tempdir>/SB3-<date and time>`` even when nothing is logged there: one empty
    folder per training run, never removed. The scripts record what they need in their rows.
    """
    from stable_baselines3.common.logger import HumanOutputFormat, Logger

    model.set_logger(Logger(folder=None, output_formats=[HumanOutputFormat(sys.stdout)] if model.verbose else []))
    return model


def save_model(model: Any, path: str | Path) -> Path:
    """Save an SB3 model atomically (a kill mid-save keeps the old file whole); returns the path."""
    from hal_learn._io import atomic_save

    atomic_save(path, model.save)
    return Path(path)


def command_line() -> str:
    return " ".join(["python", *sys.argv]) if sys.argv and sys.argv[0].endswith(".py") else ""


def write_row(rows_file: str | Path, row: Mapping[str, Any]) -> None:
    Path(rows_file).parent.mkdir(parents=True, exist_ok=True)
    append_row(rows_file, row)


def as_json_args(args: Any) -> dict[str, Any]:
    return {k: v for k, v in dataclasses.asdict(args).items()}


def result_settings(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The settings of a row that change its result: its kwargs but NON_RESULT_SETTINGS, in order."""
    return {k: v for k, v in kwargs.items() if k not in NON_RESULT_SETTINGS}


def _id_value(v: Any) -> str:
    import json

    return v if isinstance(v, str) else json.dumps(v)


def row_id(prefix: str, kwargs: Mapping[str, Any]) -> str:
    """``prefix`` then ``/name=value`` for every result setting of ``kwargs``, names sorted.

    Two rows share an id exactly when they ran the same experiment (prefix: what and where it
    was scored) with the same settings, whatever order the settings were recorded in; the
    latest of them wins in a rows file. Values are JSON (``null``, ``0.0003``), strings bare.
    """
    return "/".join([prefix, *(f"{k}={_id_value(v)}" for k, v in sorted(result_settings(kwargs).items()))])


def rows_file_of(args: Any) -> str:
    """The rows file a script appends to: ``--rows-file`` (default: scratch), or the committed
    one with ``--publish`` (which then refuses another ``--rows-file``)."""
    if getattr(args, "publish", False):
        if args.rows_file not in (SCRATCH_ROWS, PUBLISHED_ROWS):
            raise ValueError(f"--publish appends to {PUBLISHED_ROWS}; it takes no other --rows-file (got {args.rows_file})")
        return PUBLISHED_ROWS
    return args.rows_file
