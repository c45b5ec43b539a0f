# Thumbs-up on the Shadow Hand (thesis section 4.2.2): recipes/configs/her.yaml (OpenAI baselines' HER defaults)
# with the thesis's changes. One cycle is one of the thesis's iterations: 25 episodes (collected in parallel), then
# 20 updates of batch 128 per episode (500, run after the 25 episodes rather than after each one); the proposer
# (the discriminator for Directed HER) learns once per cycle, from the previous cycle's achieved goals.
base: her.yaml
env: dcg/HandReachThumbsUp-v0
targets_file: dcg/envs/data/hand_reach_thumbs_up.pt   # 75 training / 25 validation thumbs-up goals
n_envs: 25
workers: 1              # collection processes; on 2 busy cores a ParallelEnv was slower (docs/benchmarks.md)
updates: 500
batch_size: 128
cycles: 50
eval_every: 1
checkpoint_every: 5
keep_checkpoints: 1     # the 1M-transition buffer makes a checkpoint about 1 GB: keep only the newest
