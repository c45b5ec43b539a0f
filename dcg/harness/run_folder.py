"""A recipe run's folder: its config, its metrics, its checkpoints, and resuming from them.

``recipes/her.py`` and ``recipes/goalgan.py`` write one folder per run:

* ``config.yaml``: the run's config; ``resume=<folder>`` reads it back (:func:`dcg.harness.config.load_config`) and
  goes on in ``<folder>``, wherever the run was first written;
* ``metrics.csv``: one row per evaluation (and, with ``wandb=true``, the same floats to a
  :class:`~torchrl.record.loggers.WandbLogger` saving to the folder);
* history files such as ``initial_goals.pt`` or ``goals.pt``: what the curriculum did, for the plots;
* ``checkpoint/``: ``state.pt`` (the nets, optimisers and proposer state dicts, the counters and torch's random
  state) and, for HER, the replay buffer (``buffer/``): everything a resume needs to go on exactly as an
  uninterrupted run would. With ``keep_checkpoints=k`` the ``k - 1`` previous ones are kept next to it, as
  ``checkpoint.<step><n>/`` (``checkpoint.cycle8/``).

:class:`RunFolder` does that plumbing. A checkpoint is written after the history files it covers, each replaced
only once complete (:mod:`dcg.harness.checkpoint`), so an interruption leaves the previous checkpoint whole and the
history files at least as long as it; a resume reads the newest checkpoint that can be read (falling back to an older
one when it is damaged), and keeps the metrics rows and history entries up to its step. Everything is read with
``torch.load(..., weights_only=True)`` and buffer dumps are vetted first (:func:`dcg.harness.checkpoint.check_dump`): a
run folder from someone else cannot run code.
"""

from __future__ import annotations

import csv
import logging
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
import yaml

from dcg.harness.checkpoint import (
    CheckpointError,
    check_dump,
    checkpoint_folders,
    file_sizes,
    load_plain,
    write_csv_atomically,
    write_file_atomically,
    write_folder_atomically,
)
from dcg.harness.config import ConfigError
from dcg.harness.safe_folder import FULL_DISK, FolderLock, check_space, disk_full_error, folder_size, move_aside

__all__ = ["LOCK_FILE", "RunFolder", "seed_process"]

LOCK_FILE = ".lock"  # in the run folder while a process writes it (dcg.harness.safe_folder.FolderLock)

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
        >>> from dcg.harness.run_folder import seed_process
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
    """The folder of one recipe run: config, metrics rows, history files, checkpoints and resume.

    Build it with :meth:`start` from a recipe's config, or directly and then call :meth:`create` (a new run) or
    :meth:`resume` (a run with a checkpoint).

    Args:
        path (str or Path): the run folder.
        columns (sequence of str): the columns of ``metrics.csv``, in order; the rows that :meth:`log` writes have
            them all.

    Keyword Args:
        step (str): the column counting the run's progress (``"cycle"``, ``"iteration"``); the checkpointed state
            holds it under the same name, and a resume keeps the metrics rows up to its value.
        keep_checkpoints (int): how many checkpoints the folder keeps, ``>= 1``: ``checkpoint/`` and the
            ``keep_checkpoints - 1`` before it (``checkpoint.<step><n>/``), for a resume to fall back on when the
            newest cannot be read. Default ``1``.
        wandb (bool): also log each row's floats to a :class:`~torchrl.record.loggers.WandbLogger` named after the
            folder (``pip install 'dcg[wandb]'``). Default ``False``.
        wandb_mode (str): ``"offline"`` (default) or any other value for online.

    Attributes:
        path (Path): the run folder.
        checkpoint_dir (Path): ``path / "checkpoint"``, where the newest checkpoint is written.
        state (dict or None): the checkpointed state of a resumed run (see :meth:`save_checkpoint`), else ``None``.
        resumed_from (Path or None): the checkpoint folder that :attr:`state` was read from.

    Examples:
        >>> import tempfile, pathlib, torch
        >>> from dcg.harness.run_folder import RunFolder
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "run"
        >>> net = torch.nn.Linear(2, 1)
        >>> run = RunFolder(folder, ["cycle", "loss"], step="cycle", keep_checkpoints=2)
        >>> run.create({"seed": 0, "resume": None})
        >>> run.log({"cycle": 1, "loss": 0.5})
        >>> run.save_checkpoint({"net": net.state_dict(), "cycle": 1}, files={"history.pt": [1]})
        >>> run.log({"cycle": 2, "loss": 0.25})
        >>> run.save_checkpoint({"net": net.state_dict(), "cycle": 2}, files={"history.pt": [1, 2]})
        >>> sorted(p.name for p in folder.iterdir() if p.name.startswith("checkpoint"))
        ['checkpoint', 'checkpoint.cycle1']
        >>> run.log({"cycle": 3, "loss": 0.125})  # after the last checkpoint: a resume drops it
        >>> again = RunFolder(folder, ["cycle", "loss"], step="cycle")
        >>> state = again.resume()  # the checkpoint's state; metrics.csv cut back to its cycle
        >>> again.done, again.load("history.pt"), (folder / "metrics.csv").read_text().split()
        (2, [1, 2], ['cycle,loss', '1,0.5', '2,0.25'])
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
        keep_checkpoints: int = 1,
        wandb: bool = False,
        wandb_mode: str = "offline",
    ) -> None:
        if step not in columns:
            raise ValueError(f"step {step!r} must be one of the columns {list(columns)}.")
        if isinstance(keep_checkpoints, bool) or not isinstance(keep_checkpoints, int) or keep_checkpoints < 1:
            raise ValueError(f"keep_checkpoints must be an int >= 1, got {keep_checkpoints!r}.")
        self.path = Path(path)
        self.checkpoint_dir = self.path / "checkpoint"
        self.columns = list(columns)
        self.step = step
        self.keep_checkpoints = keep_checkpoints
        self.state: dict[str, Any] | None = None
        self.resumed_from: Path | None = None
        self._newest: int | None = None  # the step of checkpoint_dir, once known
        self._unreadable: list[Path] = []  # checkpoints newer than the one resumed from: moved aside at the next save
        self._problems: dict[Path, str] = {}  # why each of them could not be read
        self._lock: FolderLock | None = None
        self._wandb = wandb
        self._wandb_mode = wandb_mode
        self._logger = None

    @classmethod
    def start(
        cls, cfg: Mapping[str, Any], columns: Sequence[str], *, step: str, length: str | None = None
    ) -> RunFolder:
        """The folder ``cfg["out"]`` of a new run, or of the run to resume when ``cfg["resume"]`` is set; then seeds.

        A new run gets its ``config.yaml`` and the header of ``metrics.csv`` (:meth:`create`); a resumed one has its
        checkpoint read (:meth:`resume`). Either way torch is then seeded with ``cfg["seed"]`` (:func:`seed_process`); a
        resumed run restores its own random state later, with :meth:`restore`. The folder's lock (:data:`LOCK_FILE`,
        :class:`~dcg.harness.safe_folder.FolderLock`) is taken first, until :meth:`close`: a folder that another live
        process writes is refused, and the lock of one that was killed is taken over (the log says so). Nothing else is
        written before the checks: a new run's folder must not hold a checkpoint already (it would be lost), and a
        resumed run must have a readable checkpoint short of its length.

        Args:
            cfg (dict): the recipe's config (:func:`dcg.harness.config.load_config`), with ``out``, ``resume`` and
                ``seed``; ``keep_checkpoints``, ``wandb`` and ``wandb_mode`` when present.
            columns (sequence of str): the columns of ``metrics.csv``.

        Keyword Args:
            step (str): the progress column (see the class).
            length (str, optional): the config entry of the run's length in steps (``"cycles"``); a resume of a
                checkpoint that is already there is refused.

        Returns:
            the run folder.

        Raises:
            FolderLockedError: if another live process writes the folder (a :class:`~dcg.harness.config.ConfigError`).
            ConfigError: if a new run's folder holds a checkpoint, or a resumed run's checkpoint is at or past
                ``cfg[length]``.
            CheckpointError: if no checkpoint of a resumed run can be read.

        Examples:
            >>> import tempfile, pathlib
            >>> from dcg.harness.run_folder import RunFolder
            >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
            >>> run = RunFolder.start({"out": str(out), "resume": None, "seed": 0}, ["cycle"], step="cycle")
            >>> sorted(p.name for p in out.iterdir()), run.resumed, run.done  # .lock: held until run.close()
            (['.lock', 'config.yaml', 'metrics.csv'], False, 0)
        """
        run = cls(
            cfg["out"],
            columns,
            step=step,
            keep_checkpoints=cfg.get("keep_checkpoints", 1),
            wandb=bool(cfg.get("wandb", False)),
            wandb_mode=cfg.get("wandb_mode", "offline"),
        )
        if run.path.is_dir() or cfg["resume"] is None:  # refused while another process writes the folder
            run.path.mkdir(parents=True, exist_ok=True)
            advice = "wait for it to end, or pick another out=" if cfg["resume"] is None else "wait for it to end"
            run._lock = FolderLock(run.path / LOCK_FILE, f"out={run.path}", advice=advice).acquire()
        try:
            if cfg["resume"] is None:
                existing = checkpoint_folders(run.path)
                if existing:
                    raise ConfigError(
                        f"out={run.path} holds the checkpoint of an earlier run ({existing[0].name}/): "
                        f"resume={run.path} continues it; to start over, delete that folder or pick another out="
                    )
                run.create(cfg)
            else:
                run.load_checkpoint()
                if length is not None and run.done >= cfg[length]:
                    raise ConfigError(
                        f"{length}={cfg[length]}: the run in {run.path} is at {step} {run.done} already (its "
                        f"checkpoint {run.resumed_from.name}/); pass {length}=<more than {run.done}> to extend it"
                    )
                run.resume()
        except BaseException:  # refused: the folder is left as it was, its lock released
            run.close()
            raise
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

    def load_checkpoint(self) -> dict[str, Any]:
        """Reads the newest checkpoint that can be read into :attr:`state`; nothing in the folder changes.

        The checkpoints are tried newest first (:func:`dcg.harness.checkpoint.checkpoint_folders`): ``state.pt`` must
        load with ``weights_only=True`` and hold the :attr:`step` count, and the buffer dump must pass
        :func:`dcg.harness.checkpoint.check_dump`. When the newest fails, the log says why and which step the run
        restarts from; the ones that failed are moved aside at the next :meth:`save_checkpoint`.

        Returns:
            the checkpointed state (:attr:`state`).

        Raises:
            FileNotFoundError: if the folder has no checkpoint.
            CheckpointError: if none can be read; the message names each one and why.
        """
        folders = checkpoint_folders(self.path)
        if not folders:
            raise FileNotFoundError(f"{self.checkpoint_dir} is missing: {self.path} has no checkpoint to resume from.")
        problems = []
        for folder in folders:
            try:
                state = self._read_checkpoint(folder)
            except CheckpointError as error:
                problems.append(str(error))
                self._problems[folder] = str(error)
                continue
            break
        else:
            advice = (
                "keep_checkpoints=2 or more keeps older ones to fall back on"
                if self.keep_checkpoints == 1
                else "the older ones are damaged too"
            )
            raise CheckpointError(
                f"{self.path} has no checkpoint that can be read: {'; '.join(problems)}. To start the run over, "
                f"delete its checkpoint folders and run it again with out={self.path} ({advice})"
            )
        for name in state.get("history_files", ()):  # shared by every checkpoint: no older one to fall back on
            try:
                load_plain(self.path / name)
            except CheckpointError as error:
                raise CheckpointError(f"{error}: the run's history cannot be read, so it cannot be resumed") from None
        self.state, self.resumed_from = state, folder
        self._unreadable = folders[: folders.index(folder)]
        self._newest = self.done if folder == self.checkpoint_dir else None
        if problems:
            logger.warning(
                "%s cannot be read (%s); resuming from %s, %s %d: the metrics rows after it are dropped",
                ", ".join(f"{p.name}/" for p in self._unreadable),
                "; ".join(problems),
                folder.name + "/",
                self.step,
                self.done,
            )
        return state

    def _read_checkpoint(self, folder: Path) -> dict[str, Any]:
        state = load_plain(folder / "state.pt")
        if (
            not isinstance(state, dict)
            or isinstance(state.get(self.step), bool)
            or not isinstance(state.get(self.step), int)
        ):
            raise CheckpointError(
                f"{folder / 'state.pt'} is not a checkpoint of this run (it has no {self.step} count)"
            )
        if (folder / "buffer").exists():
            check_dump(folder / "buffer", state.get("buffer_files"))
        return state

    def resume(self) -> dict[str, Any]:
        """Reads the checkpoint (:meth:`load_checkpoint`, unless done already) and cuts ``metrics.csv`` back to its
        step.

        Returns:
            the checkpointed state (:attr:`state`).

        Raises:
            FileNotFoundError: if the folder has no checkpoint.
            CheckpointError: if none can be read.
        """
        if self.state is None:
            self.load_checkpoint()
        rows = []
        if (self.path / "metrics.csv").is_file():
            with (self.path / "metrics.csv").open(newline="") as f:
                rows = [r for r in csv.DictReader(f) if _step_of(r, self.step) <= self.done]
        write_csv_atomically(self.path / "metrics.csv", self.columns, rows)
        logger.info("resumed %s at %s %d (%s/)", self.path, self.step, self.done, self.resumed_from.name)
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
        """A history file of the folder (written by :meth:`save_checkpoint`'s ``files``), read with
        ``weights_only=True`` (:func:`dcg.harness.checkpoint.load_plain`)."""
        return load_plain(self.path / name)

    def restore(self, *, buffer: Any = None, **objects: Any) -> None:
        """Loads the checkpointed state into a resumed run's objects, then restores torch's random state.

        Nothing happens for a new run. Each keyword names an entry of :attr:`state`: ``obj.load_state_dict(
        state[name])`` is called in the order given; then the replay buffer is loaded from the checkpoint's
        ``buffer/`` (``buffer.loads``; :meth:`load_checkpoint` vetted it) and torch's global random state set
        to the checkpoint's. Call it again with the proposer after building a collector: building one resets its
        env (the proposer draws goals) and draws random numbers.

        Keyword Args:
            buffer (ReplayBuffer, optional): the replay buffer saved with the checkpoint.
            **objects: the objects to restore, by their entry in the state (``loss=loss, proposer=proposer``).
        """
        if self.state is None:
            return
        for name, obj in objects.items():
            obj.load_state_dict(self.state[name])
        if buffer is not None:
            buffer.loads(self.resumed_from / "buffer")  # vetted by load_checkpoint (check_dump)
        torch.set_rng_state(self.state["torch_rng"])

    def restore_cuda_rng(self, device: torch.device | str) -> None:
        """A resumed run on a GPU: CUDA's random state on ``device`` as the checkpoint saved it
        (:meth:`cuda_rng_state`); nothing on the CPU or for a new run."""
        if self.state is not None and torch.device(device).type == "cuda" and "cuda_rng" in self.state:
            torch.cuda.set_rng_state(self.state["cuda_rng"], device=torch.device(device))

    @staticmethod
    def cuda_rng_state(device: torch.device | str) -> dict[str, torch.Tensor]:
        """``{"cuda_rng": <state>}`` of ``device`` for a checkpoint's counters when it is a GPU, else ``{}``.

        Examples:
            >>> RunFolder.cuda_rng_state("cpu")
            {}
        """
        if torch.device(device).type != "cuda":
            return {}
        return {"cuda_rng": torch.cuda.get_rng_state(torch.device(device))}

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

    def rows(self, columns: Sequence[str]) -> list[list[float]]:
        """The values of ``columns`` in each row of ``metrics.csv`` so far (after a resume: up to its checkpoint); an
        empty cell reads as NaN.

        Examples:
            >>> import tempfile, pathlib
            >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
            >>> run = RunFolder.start({"out": str(out), "resume": None, "seed": 0}, ["cycle", "loss"], step="cycle")
            >>> run.log({"cycle": 1, "loss": 0.5})
            >>> run.rows(["cycle", "loss"])
            [[1.0, 0.5]]
        """
        with (self.path / "metrics.csv").open(newline="") as f:
            return [[float(row[c] or "nan") for c in columns] for row in csv.DictReader(f)]

    def save_checkpoint(
        self, state: Mapping[str, Any], *, buffer: Any = None, files: Mapping[str, Any] | None = None
    ) -> None:
        """Writes the history ``files``, then ``checkpoint/`` with ``state.pt`` (and the buffer), each atomically.

        The previous ``checkpoint/`` becomes ``checkpoint.<step><n>/`` and only the newest :attr:`keep_checkpoints`
        are kept (with ``1``, the previous one is deleted once the new one is in place). Checkpoints that a resume
        could not read are moved aside, to ``checkpoint.unreadable-<time>/``, never deleted (the log says so).

        Args:
            state (dict): what a resume needs (state dicts and counters: tensors and plain containers, which load
                with ``weights_only=True``); it must hold the :attr:`step` entry. ``torch_rng``, torch's random state
                now, is added, with ``history_files`` (the names of ``files``) and ``buffer_files`` (the files of
                the buffer dump and their sizes), which :meth:`load_checkpoint` checks.

        Keyword Args:
            buffer (ReplayBuffer, optional): dumped to ``checkpoint/buffer`` (``buffer.dumps``).
            files (dict of str to object, optional): history files of the folder, saved with ``torch.save`` first,
                so that a resume finds every step up to the checkpoint's in them.

        Raises:
            DiskFullError: if the free space is under the size of the newest checkpoint (or, for the first, of the
                buffer's storage), checked before anything is written, or the disk fills up (``ENOSPC``) during the
                write: the part written is removed, the previous checkpoint and ``metrics.csv`` are left as they
                were, and the message names the folder and the space needed.
        """
        if self.step not in state:
            raise KeyError(f"the checkpoint state must hold the run's step {self.step!r}.")
        previous = (
            f"the previous checkpoint ({self.step} {self._newest})" if self._newest is not None else "no checkpoint"
        )
        what = f"the checkpoint of {self.step} {state[self.step]}"
        kept = f"{previous} and metrics.csv are intact: free some space, then resume={self.path} goes on from there"
        check_space(self.path, self._checkpoint_size(buffer), what, kept)  # before a memmap meets a full disk
        try:
            self._save_checkpoint(state, buffer, files or {})
        except OSError as error:
            if error.errno not in FULL_DISK:
                raise
            tmp = self.checkpoint_dir.with_name("checkpoint.tmp")
            need = max(folder_size(tmp), self._checkpoint_size(buffer), 1)
            shutil.rmtree(tmp, ignore_errors=True)  # the part written: its space back
            raise disk_full_error(error, self.path, what, need, kept) from None

    def _checkpoint_size(self, buffer: Any) -> int:
        """About the bytes a checkpoint takes: the newest one's, else the replay buffer's storage (``0``: unknown)."""
        folders = checkpoint_folders(self.path)
        if folders:
            return folder_size(folders[0])
        try:
            return int(buffer.storage._storage.bytes())  # a TensorDict storage of TorchRL: memmaps at full capacity
        except Exception:  # no buffer, or another storage: not known before it is written
            return 0

    def _save_checkpoint(self, state: Mapping[str, Any], buffer: Any, files: Mapping[str, Any]) -> None:
        for name, obj in files.items():
            write_file_atomically(self.path / name, lambda path, obj=obj: torch.save(obj, path))
        for folder in self._unreadable:  # newer than the checkpoint resumed from, and not readable: kept aside
            if folder.exists():
                aside = move_aside(folder, "unreadable")
                logger.warning(
                    "moved %s/ aside to %s/: it could not be read (%s); delete it once nobody needs it",
                    folder.name,
                    aside.name,
                    self._problems.get(folder, "see above"),
                )
        self._unreadable = []

        def write(folder: Path) -> None:
            extra = {"history_files": sorted(files)}
            if buffer is not None:
                buffer.dumps(folder / "buffer")
                extra["buffer_files"] = file_sizes(folder / "buffer")
            torch.save({**state, **extra, "torch_rng": torch.get_rng_state()}, folder / "state.pt")

        keep_as = None
        if self.keep_checkpoints > 1 and self._newest is not None:
            keep_as = self.path / f"checkpoint.{self.step}{self._newest}"
        write_folder_atomically(self.checkpoint_dir, write, keep_as=keep_as)
        self._newest = int(state[self.step])
        older = [p for p in checkpoint_folders(self.path) if p.name not in ("checkpoint", "checkpoint.old")]
        for folder in older[self.keep_checkpoints - 1 :]:
            shutil.rmtree(folder)

    def _open_logger(self) -> None:
        if self._wandb and self._logger is None:
            from torchrl.record.loggers import WandbLogger  # optional dependency: pip install 'dcg[wandb]'

            self._logger = WandbLogger(
                exp_name=self.path.name, offline=self._wandb_mode == "offline", save_dir=str(self.path)
            )

    def close(self) -> None:
        """Releases the folder's lock (:data:`LOCK_FILE`) and ends the wandb run, if one is open. wandb's service
        process writes the run's files on its own time: they are complete once that process has exited
        (``wandb.teardown()``, or at Python's exit)."""
        if self._logger is not None:
            self._logger.experiment.finish()
            self._logger = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r}, step={self.step!r}, done={self.done})"


def _step_of(row: Mapping[str, Any], step: str) -> float:
    """A metrics row's step; a row cut short (by a kill in the middle of writing it) counts as past every step."""
    try:
        return int(row[step])
    except (TypeError, ValueError):
        return float("inf")
