"""A recipe run's folder: its config, its metrics, its checkpoint, and resuming from it.

``recipes/her.py`` and ``recipes/goalgan.py`` write one folder per run:

* ``config.yaml``: the run's config; ``resume=<folder>`` reads it back (:func:`dcg.config.load_config`);
* ``metrics.csv``: one row per evaluation (and, with ``wandb=true``, the same floats to a
  :class:`~torchrl.record.loggers.WandbLogger` saving to the folder);
* history files such as ``initial_goals.pt`` or ``goals.pt``: what the curriculum did, for the plots;
* ``checkpoint/``: ``state.pt`` (the nets, optimisers and proposer state dicts, the counters and torch's random
  state) and, for HER, the replay buffer (``buffer/``): everything a resume needs to go on exactly as an
  uninterrupted run would.

:class:`RunFolder` does that plumbing. A checkpoint is written after the history files it covers, each replaced
only once complete (:mod:`dcg.checkpoint`), so an interruption leaves the previous checkpoint whole and the history
files at least as long as it; a resume keeps the metrics rows and history entries up to the checkpoint's step.
"""

from __future__ import annotations

import csv
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
import yaml

from dcg.checkpoint import write_csv_atomically, write_file_atomically, write_folder_atomically

__all__ = ["RunFolder", "seed_process"]

logger = logging.getLogger(__name__)


def seed_process(seed: int) -> None:
    """Seeds torch's global generator and sets the process up as the recipes run: one thread, denormals flushed.

    One thread: the recipes' nets are small, and one thread is faster for them than several (see
    ``docs/benchmarks.md``). Flushing denormals: after a few hundred updates Adam's moments of dead ReLU units decay
    into subnormal floats, which slow every update (``benchmarks/train_throughput.py --keep-denormals`` measures it).

    Args:
        seed (int): the seed of ``torch.manual_seed``.

    Examples:
        >>> import torch
        >>> from dcg.run_folder import seed_process
        >>> seed_process(0)
        >>> a = torch.rand(2)
        >>> seed_process(0)
        >>> torch.equal(a, torch.rand(2)), torch.get_num_threads()
        (True, 1)
    """
    torch.manual_seed(seed)
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)


class RunFolder:
    """The folder of one recipe run: config, metrics rows, history files, checkpoint and resume.

    Build it with :meth:`start` from a recipe's config, or directly and then call :meth:`create` (a new run) or
    :meth:`resume` (a run with a checkpoint).

    Args:
        path (str or Path): the run folder.
        columns (sequence of str): the columns of ``metrics.csv``, in order; the rows that :meth:`log` writes have
            them all.

    Keyword Args:
        step (str): the column counting the run's progress (``"cycle"``, ``"iteration"``); the checkpointed state
            holds it under the same name, and a resume keeps the metrics rows up to its value.
        wandb (bool): also log each row's floats to a :class:`~torchrl.record.loggers.WandbLogger` named after the
            folder (``pip install 'dcg[wandb]'``). Default ``False``.
        wandb_mode (str): ``"offline"`` (default) or any other value for online.

    Attributes:
        path (Path): the run folder.
        checkpoint_dir (Path): ``path / "checkpoint"``.
        state (dict or None): the checkpointed state of a resumed run (see :meth:`save_checkpoint`), else ``None``.

    Examples:
        >>> import tempfile, pathlib, torch
        >>> from dcg.run_folder import RunFolder
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "run"
        >>> net = torch.nn.Linear(2, 1)
        >>> run = RunFolder(folder, ["cycle", "loss"], step="cycle")
        >>> run.create({"seed": 0, "resume": None})
        >>> run.log({"cycle": 1, "loss": 0.5})
        >>> run.save_checkpoint({"net": net.state_dict(), "cycle": 1}, files={"history.pt": [1]})
        >>> run.log({"cycle": 2, "loss": 0.25})  # after the checkpoint: a resume drops it
        >>> again = RunFolder(folder, ["cycle", "loss"], step="cycle")
        >>> state = again.resume()  # the checkpoint's state; metrics.csv cut back to its cycle
        >>> again.done, again.load("history.pt"), (folder / "metrics.csv").read_text().split()
        (1, [1], ['cycle,loss', '1,0.5'])
        >>> other = torch.nn.Linear(2, 1)
        >>> again.restore(net=other)  # the state dicts, then torch's random state
        >>> torch.equal(other.weight, net.weight)
        True
    """

    def __init__(
        self,
        path: str | Path,
        columns: Sequence[str],
        *,
        step: str,
        wandb: bool = False,
        wandb_mode: str = "offline",
    ) -> None:
        if step not in columns:
            raise ValueError(f"step {step!r} must be one of the columns {list(columns)}.")
        self.path = Path(path)
        self.checkpoint_dir = self.path / "checkpoint"
        self.columns = list(columns)
        self.step = step
        self.state: dict[str, Any] | None = None
        self._wandb = wandb
        self._wandb_mode = wandb_mode
        self._logger = None

    @classmethod
    def start(cls, cfg: Mapping[str, Any], columns: Sequence[str], *, step: str) -> RunFolder:
        """The folder ``cfg["out"]`` of a new run, or of the run to resume when ``cfg["resume"]`` is set; then seeds.

        A new run gets its ``config.yaml`` and the header of ``metrics.csv`` (:meth:`create`); a resumed one has its
        checkpoint read (:meth:`resume`). Either way torch is then seeded with ``cfg["seed"]``
        (:func:`seed_process`); a resumed run restores its own random state later, with :meth:`restore`.

        Args:
            cfg (dict): the recipe's config (:func:`dcg.config.load_config`), with ``out``, ``resume`` and ``seed``;
                ``wandb`` and ``wandb_mode`` when present.
            columns (sequence of str): the columns of ``metrics.csv``.

        Keyword Args:
            step (str): the progress column (see the class).

        Returns:
            the run folder.

        Examples:
            >>> import tempfile, pathlib
            >>> from dcg.run_folder import RunFolder
            >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
            >>> run = RunFolder.start({"out": str(out), "resume": None, "seed": 0}, ["cycle"], step="cycle")
            >>> sorted(p.name for p in out.iterdir()), run.resumed, run.done
            (['config.yaml', 'metrics.csv'], False, 0)
        """
        run = cls(
            cfg["out"],
            columns,
            step=step,
            wandb=bool(cfg.get("wandb", False)),
            wandb_mode=cfg.get("wandb_mode", "offline"),
        )
        if cfg["resume"] is None:
            run.create(cfg)
        else:
            run.resume()
        seed_process(cfg["seed"])
        return run

    # -- a new run, or a resumed one ------------------------------------------------------------------------------
    def create(self, cfg: Mapping[str, Any]) -> None:
        """Makes the folder, writes ``config.yaml`` (``cfg`` without its ``resume`` entry) and the metrics header.

        Args:
            cfg (dict): the run's config.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / "config.yaml").write_text(yaml.safe_dump({k: v for k, v in cfg.items() if k != "resume"}))
        write_csv_atomically(self.path / "metrics.csv", self.columns, [])
        self._open_logger()

    def resume(self) -> dict[str, Any]:
        """Reads ``checkpoint/state.pt`` into :attr:`state` and cuts ``metrics.csv`` back to the checkpoint's step.

        Returns:
            the checkpointed state (:attr:`state`).

        Raises:
            FileNotFoundError: if the folder has no checkpoint.
        """
        state_path = self.checkpoint_dir / "state.pt"
        if not state_path.is_file():
            raise FileNotFoundError(f"{state_path} is missing: {self.path} has no checkpoint to resume from.")
        self.state = torch.load(state_path, weights_only=False)  # the recipe's own pickle
        with (self.path / "metrics.csv").open(newline="") as f:
            rows = [r for r in csv.DictReader(f) if int(r[self.step]) <= self.done]
        write_csv_atomically(self.path / "metrics.csv", self.columns, rows)
        logger.info("resumed %s at %s %d", self.path, self.step, self.done)
        self._open_logger()
        return self.state

    @property
    def resumed(self) -> bool:
        """Whether the run goes on from a checkpoint."""
        return self.state is not None

    @property
    def done(self) -> int:
        """The steps (cycles, iterations) done before this process started: the checkpoint's, or ``0``."""
        return 0 if self.state is None else int(self.state[self.step])

    def load(self, name: str) -> Any:
        """``torch.load`` of a history file of the folder (written by :meth:`save_checkpoint`'s ``files``)."""
        return torch.load(self.path / name, weights_only=False)

    def restore(self, *, buffer: Any = None, **objects: Any) -> None:
        """Loads the checkpointed state into a resumed run's objects, then restores torch's random state.

        Nothing happens for a new run. Each keyword names an entry of :attr:`state`: ``obj.load_state_dict(
        state[name])`` is called in the order given; then the replay buffer is loaded from ``checkpoint/buffer``
        (``buffer.loads``) and torch's global random state set to the checkpoint's. Call it again with the proposer
        after building a collector: building one resets its env (the proposer draws goals) and draws random numbers.

        Keyword Args:
            buffer (ReplayBuffer, optional): the replay buffer saved with the checkpoint.
            **objects: the objects to restore, by their entry in the state (``loss=loss, proposer=proposer``).
        """
        if self.state is None:
            return
        for name, obj in objects.items():
            obj.load_state_dict(self.state[name])
        if buffer is not None:
            buffer.loads(self.checkpoint_dir / "buffer")
        torch.set_rng_state(self.state["torch_rng"])

    # -- during the run -------------------------------------------------------------------------------------------
    def log(self, row: Mapping[str, Any], *, step: int | None = None) -> None:
        """Appends a row to ``metrics.csv`` and, with wandb on, logs its floats at ``step``.

        Args:
            row (dict): a value per column (an empty string for none).

        Keyword Args:
            step (int, optional): the wandb step (the recipes use env steps). Default: the row's progress column.
        """
        with (self.path / "metrics.csv").open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns).writerow(row)
        if self._logger is not None:
            for key, value in row.items():
                if isinstance(value, float):
                    self._logger.log_scalar(key, value, step=row[self.step] if step is None else step)

    def save_checkpoint(
        self, state: Mapping[str, Any], *, buffer: Any = None, files: Mapping[str, Any] | None = None
    ) -> None:
        """Writes the history ``files``, then ``checkpoint/`` with ``state.pt`` (and the buffer), each atomically.

        Args:
            state (dict): what a resume needs (state dicts and counters); it must hold the :attr:`step` entry.
                ``torch_rng``, torch's random state now, is added.

        Keyword Args:
            buffer (ReplayBuffer, optional): dumped to ``checkpoint/buffer`` (``buffer.dumps``).
            files (dict of str to object, optional): history files of the folder, ``torch.save``d first, so that a
                resume finds every step up to the checkpoint's in them.
        """
        if self.step not in state:
            raise KeyError(f"the checkpoint state must hold the run's step {self.step!r}.")
        for name, obj in (files or {}).items():
            write_file_atomically(self.path / name, lambda path, obj=obj: torch.save(obj, path))

        def write(folder: Path) -> None:
            if buffer is not None:
                buffer.dumps(folder / "buffer")
            torch.save({**state, "torch_rng": torch.get_rng_state()}, folder / "state.pt")

        write_folder_atomically(self.checkpoint_dir, write)

    def _open_logger(self) -> None:
        if self._wandb and self._logger is None:
            from torchrl.record.loggers import WandbLogger  # optional dependency: pip install 'dcg[wandb]'

            self._logger = WandbLogger(
                exp_name=self.path.name, offline=self._wandb_mode == "offline", save_dir=str(self.path)
            )

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r}, step={self.step!r}, done={self.done})"
