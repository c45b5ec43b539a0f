"""The GoalGAN recipe's PPO update: TorchRL's ClipPPOLoss on TensorDict minibatches against dcg's TanhNormalPPOLoss.

    python benchmarks/ppo_update.py              # thesis defaults: 10 epochs x 33 minibatches of one batch, 5 rounds
    python benchmarks/ppo_update.py --quick      # 2 epochs, 3 rounds (a smoke run, not for figures)
    python benchmarks/ppo_update.py policy_scale=1.0 entropy_coef=0.01      # any recipes/configs/goalgan.yaml entry

Collects one PPO batch with ``recipes/goalgan.py``'s own pieces (``build_task``, ``make_env``, ``build_agent``,
``make_collector``: ``goals_per_iteration`` episodes of 150 steps towards uniform box goals, 22,500 rows at the thesis
defaults), then times ``ppo_update`` (GAE, then ``epochs`` passes of ``minibatches`` gradient steps: loss, backward,
``clip_grad_norm_``, Adam) on copies of it for three peers, each with its own agent built from the same seed:

* ``before``: ``ppo_loss=torchrl`` with Adam's default single-tensor loop, i.e. the update as the recipe ran it
  before ``TanhNormalPPOLoss`` (``ClipPPOLoss`` on ``flat[index]`` TensorDict minibatches);
* ``torchrl``: ``ppo_loss=torchrl`` as the recipe builds it now (``foreach`` Adam);
* ``tanh_normal``: the recipe's default, ``dcg.objectives.TanhNormalPPOLoss`` on rows of plain tensors.

Before each call every agent goes back to its initial parameters and optimiser state and the global seed is reset,
so every round of every peer does the same work; the script checks that the three peers end with the same
parameters, bit for bit, then prints the medians of interleaved rounds (after one warm-up call each) of the process's
CPU time (one thread), per call and per gradient step, and each peer's time over ``tanh_normal``'s in the same
round (median, min .. max).
"""

import argparse
import copy
import os
import statistics
import tempfile
import time

import torch
from recipe_files import load_recipe  # benchmarks/ is on sys.path when this file is run as a script

PEERS = ("before", "torchrl", "tanh_normal")


def build(recipe, overrides: list[str], peer: str, out: str):
    """A peer's config and agent (seed 0: the same initial networks for every peer) and its initial state."""
    ppo_loss = "torchrl" if peer == "before" else peer
    cfg = recipe.load_goalgan_config(
        ["method=uniform_box", "progress=false", *overrides, f"ppo_loss={ppo_loss}", f"out={out}"]
    )
    torch.manual_seed(0)
    task = recipe.build_task(cfg)
    env = recipe.make_env(cfg, task, cfg["goals_per_iteration"], recipe.build_proposer(cfg, task))
    agent = recipe.build_agent(cfg, task, env)
    if peer == "before":
        agent.optim = torch.optim.Adam(agent.loss.parameters(), lr=cfg["lr"])  # the single-tensor default
    return cfg, task, env, agent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="2 epochs, 3 rounds")
    parser.add_argument("overrides", nargs="*", help="key=value overrides of recipes/configs/goalgan.yaml")
    args = parser.parse_args()
    overrides = ["epochs=2", *args.overrides] if args.quick else args.overrides
    rounds = 3 if args.quick else args.rounds
    torch.set_num_threads(1)
    recipe = load_recipe("goalgan")
    with tempfile.TemporaryDirectory() as tmp:
        peers = {peer: build(recipe, overrides, peer, f"{tmp}/{peer}") for peer in PEERS}
        cfg, task, env, agent = peers["tanh_normal"]
        collector = recipe.make_collector(cfg, task, env, agent.actor, iterations=1)
        batch = next(iter(collector)).exclude("loc", "scale", "policy_input", ("next", "policy_input"))
        collector.shutdown()
    for _, _, _, agent in peers.values():  # statistics of the batch, as after the recipe's first update
        agent.obs_norm.update(batch["observation"])
        agent.goal_norm.update(batch["desired_goal"])
    initial = {peer: copy.deepcopy((a.loss.state_dict(), a.optim.state_dict())) for peer, (_, _, _, a) in peers.items()}
    steps = cfg["epochs"] * len(torch.arange(batch.numel()).split(batch.numel() // cfg["minibatches"]))

    def call(peer: str) -> float:
        cfg, _, _, agent = peers[peer]
        agent.loss.load_state_dict(initial[peer][0])
        agent.optim.load_state_dict(initial[peer][1])
        data = batch.clone()
        torch.manual_seed(1)
        start = time.process_time()
        recipe.ppo_update(cfg, agent, data)
        return time.process_time() - start

    times = {peer: [] for peer in PEERS}
    for peer in PEERS:  # warm-up
        call(peer)
    for _ in range(rounds):
        for peer in PEERS:
            times[peer].append(call(peer))
    final = {peer: a.loss.state_dict() for peer, (_, _, _, a) in peers.items()}
    same = all(torch.equal(final[peer][k], final["tanh_normal"][k]) for peer in PEERS for k in final[peer])

    print(f"recipes/goalgan.py ppo_update: {batch.numel()} rows, {steps} gradient steps {' '.join(overrides)}")
    print(f"CPU time, one thread, medians of {rounds} interleaved rounds; load average {os.getloadavg()[0]:.1f}")
    print(f"final parameters of the three peers bitwise equal: {same}\n")
    print("| peer | s per update | ms per step | min .. max s | time / tanh_normal's (min .. max) |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for peer in PEERS:
        t = statistics.median(times[peer])
        ratios = [a / b for a, b in zip(times[peer], times["tanh_normal"], strict=True)]  # round by round
        print(
            f"| {peer} | {t:.2f} | {t / steps * 1e3:.2f} | {min(times[peer]):.2f} .. {max(times[peer]):.2f} "
            f"| {statistics.median(ratios):.2f}x ({min(ratios):.2f} .. {max(ratios):.2f}) |"
        )
    if not same:
        raise SystemExit("the peers' parameters differ")


if __name__ == "__main__":
    main()
