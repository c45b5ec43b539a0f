"""Grid env steps per second and HER sampling time on one device: what ``benchmarks/gpu_check.sh`` measures on a GPU.

* ``CrossGrid step_and_maybe_reset(n)``: ``dcg.envs.CrossGrid(batch_size=n, device=...)`` stepped by
  ``env.step_and_maybe_reset`` in a Python loop with random actions made on the device before the clock starts
  (one ``reset`` per 150-step episode, included), for each ``n`` of ``--envs``;
* ``HER sample(b)``: a ``TensorDictReplayBuffer`` over ``IndexSelectStorage(capacity, device=...)`` filled with
  CrossGrid-like transitions (150-step trajectories), ``HindsightSampler(strategy="future", k=4)`` and
  ``HindsightRelabel``: the time of one ``buffer.sample()`` of ``b`` rows (``--batch``).

Each measurement runs at least ``--min-time`` seconds after a warm-up, the device synchronised (``torch.cuda.
synchronize``) before the clock is read; ``--repeats`` rounds, the median reported. Prints one line per figure
(``figure <name>: <value> <unit>``), which is what ``gpu_check.sh`` collects.

Usage (from the repository root)::

    python benchmarks/device_throughput.py --device cuda [--envs 4096,16384,65536] [--capacity 1000000]
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Callable

import numpy as np
import torch
from tensordict import TensorDict

from dcg import GoalReward
from dcg.buffers import HindsightReplayBuffer
from dcg.envs import CrossGrid
from dcg.storages import IndexSelectStorage

logger = logging.getLogger("device_throughput")
HORIZON = 150


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _timed(chunk: Callable[[], int], min_time: float, device: torch.device) -> float:
    """Units per second of ``chunk`` (which returns the units it did), for at least ``min_time`` seconds."""
    chunk()  # warm-up
    _sync(device)
    units, start = 0, time.perf_counter()
    while True:
        units += chunk()
        _sync(device)
        elapsed = time.perf_counter() - start
        if elapsed >= min_time:
            return units / elapsed


def grid_chunk(n: int, device: torch.device) -> Callable[[], int]:
    """One episode of ``n`` CrossGrids on ``device``: ``HORIZON`` ``step_and_maybe_reset`` calls."""
    env = CrossGrid(batch_size=n, seed=0, device=device)
    actions = torch.rand(8, n, 2, device=device) * 2 - 1
    state = {"td": env.reset()}

    def chunk() -> int:
        td = state["td"]
        for t in range(HORIZON):
            td["action"] = actions[t % len(actions)]
            _, td = env.step_and_maybe_reset(td)
        state["td"] = td
        return n * HORIZON

    return chunk


def sample_chunk(capacity: int, batch: int, device: torch.device) -> Callable[[], int]:
    """One ``buffer.sample()`` of ``batch`` rows from ``capacity`` stored transitions on ``device``."""
    g = torch.Generator().manual_seed(0)
    data = TensorDict(
        {
            "observation": torch.randn(capacity, 8, generator=g),
            "desired_goal": torch.rand(capacity, 2, generator=g) * 2 - 1,
            "action": torch.rand(capacity, 2, generator=g) * 2 - 1,
            "collector": {"traj_ids": torch.arange(capacity) // HORIZON},
            "next": {
                "observation": torch.randn(capacity, 8, generator=g),
                "achieved_goal": torch.rand(capacity, 2, generator=g) * 2 - 1,
                "reward": -torch.ones(capacity, 1),
                "done": (torch.arange(capacity) % HORIZON == HORIZON - 1)[:, None],
            },
        },
        [capacity],
    )
    data["next", "reward"] = GoalReward(0.02)(data["next", "achieved_goal"], data["desired_goal"])  # consistent
    data = data.to(device)
    buffer = HindsightReplayBuffer(
        IndexSelectStorage(capacity, device=device), GoalReward(0.02), strategy="future", k=4, batch_size=batch
    )
    buffer.extend(data)

    def chunk() -> int:
        buffer.sample()
        return 1

    return chunk


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cuda", help="torch device (default cuda)")
    parser.add_argument("--envs", default="4096,16384,65536", help="grid batch sizes, comma-separated")
    parser.add_argument("--capacity", type=int, default=1_000_000, help="transitions stored for sampling")
    parser.add_argument("--batch", type=int, default=256, help="rows per HER sample (default 256)")
    parser.add_argument("--min-time", type=float, default=1.0, help="seconds per measurement (default 1)")
    parser.add_argument("--repeats", type=int, default=3, help="rounds, the median is reported (default 3)")
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda: CUDA is not available here (torch.cuda.is_available() is False)")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(1)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU, 1 thread"
    logger.info("device %s (%s); torch %s", device, name, torch.__version__)
    chunks = {f"CrossGrid step_and_maybe_reset(n={n})": grid_chunk(int(n), device) for n in args.envs.split(",")}
    chunks[f"HER sample(b={args.batch}) of {args.capacity:,}"] = sample_chunk(args.capacity, args.batch, device)
    for label, chunk in chunks.items():
        rates = [_timed(chunk, args.min_time, device) for _ in range(args.repeats)]
        rate = float(np.median(rates))
        if label.startswith("HER"):
            print(f"figure {device.type} {label}: {1e3 / rate:.3f} ms per sample", flush=True)
        else:
            print(f"figure {device.type} {label}: {rate:,.0f} steps/s", flush=True)


if __name__ == "__main__":
    main()
