# gymnasium-robotics' PointMaze and AntMaze with plain HER (goals=env: the env's own goals, noisy centres of its free
# cells; no targets_file: coverage on n_eval_target goals the env draws itself, seeded by eval_seed). Their sparse
# reward is 1 at the goal and 0 otherwise: the recipe reads that off the env and clips its critic's targets to
# [0, 1 / (1 - gamma)]. Baselines published no maze settings: these are recipes/configs/her_fetch.yaml's (baselines'
# Fetch: 2 episodes, then 40 updates of batch 256, per cycle) with a shorter discount than 1 - 1/T for the long
# episodes (PointMaze_UMaze-v3: 300 steps). They are a starting point, not a measured recipe: one seed of 40 cycles
# (24,000 env steps) stayed at target coverage 0.12-0.22 (goals near the start), with updates=40 and with updates=200.
#   python recipes/her.py config=recipes/configs/her_maze.yaml                        # PointMaze_UMaze-v3
#   python recipes/her.py config=recipes/configs/her_maze.yaml env=AntMaze_UMaze-v5 cycles=500
base: her.yaml
env: PointMaze_UMaze-v3
goals: env
n_envs: 2
updates: 40
batch_size: 256
gamma: 0.98             # 1 - 1/300 bootstraps a sparse reward over 300 steps: slow to learn at this budget
buffer_size: 200000     # a run stores cycles x 600 transitions; checkpoints dump the whole storage
cycles: 50              # 50 x 2 episodes x 300 steps = 30,000 env steps
eval_every: 5
n_eval_target: 50
checkpoint_every: 25
