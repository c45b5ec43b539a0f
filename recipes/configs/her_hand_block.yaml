# Cube rotation by 90 degrees about x on the Shadow Hand (thesis section 4.2.3): recipes/configs/her.yaml (OpenAI
# baselines' HER defaults) with the thesis's changes. One cycle is one of the thesis's iterations: 50 episodes
# (collected in parallel), then 20 updates of batch 128 per episode (1000, after the 50 episodes).
base: her.yaml
env: dcg/HandBlockRotateX-v0
targets_file: dcg/envs/data/hand_block_rotate_x.pt    # 75 training / 25 validation rotated-cube goals
# The thesis kept Plappert et al.'s env for the cube (it changed the substeps for the thumbs-up only): 20 MuJoCo
# steps per env step, so the 75 steps are 3 s (dcg's id defaults to 5, 0.75 s: no run covered a validation goal in
# 40 cycles, where Prio with 20 did from cycle 23); the cube's position counts (the thesis's 0.05 m threshold), so a
# cube dropped off the palm in the right orientation is not a success (with the position ignored, Prio's goals went
# to such cubes for cycles on end). See docs/results.md, "Cube rotation at the thesis's time step".
env_kwargs: {n_substeps: 20, target_position: fixed}
uniform_env_kwargs: {goal_distribution: uniform}     # HER Uniform: uniformly random cube orientations
n_envs: 50
workers: 1              # collection processes; on 2 busy cores a ParallelEnv was slower (docs/benchmarks.md)
updates: 1000
batch_size: 128
cycles: 50
eval_every: 1
checkpoint_every: 5
keep_checkpoints: 1     # the 1M-transition buffer makes a checkpoint about 1 GB: keep only the newest
