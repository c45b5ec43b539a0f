# The grid worlds' HER settings: recipes/configs/her.yaml (OpenAI baselines' defaults) with the changes below,
# each measured on CrossGrid with goals=uniform, 6000 updates (docs/results.md, "Choosing the grid settings"):
# with baselines' defaults whole-space coverage stayed at 0.05-0.2; with these it reached 0.65 and target coverage 1.0.
base: her.yaml
hidden: [64, 64]        # 2-D goals: small nets, cheaper updates than 3 x 256 (timings: docs/benchmarks.md)
activation: tanh        # what the runs in docs/results.md used (torchrl MLP's default); baselines uses relu
buffer_size: 200000     # a run stores at most 90,000 transitions; checkpoints dump the whole storage
updates: 200            # per cycle of 10 episodes (1500 steps)
gamma: 0.98             # baselines' value for 50-step tasks; 1 - 1/150 bootstraps too slowly at this budget
polyak: 0.995           # after every update; 0.9987 left the critic's values near 0 for thousands of updates
action_l2: 0.0          # one step's acceleration changes Q very little, so the penalty kept the agent still
cycles: 40
