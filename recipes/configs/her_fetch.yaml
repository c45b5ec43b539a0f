# gymnasium-robotics' Fetch tasks with plain HER: recipes/configs/her.yaml (OpenAI baselines' HER defaults) with
# baselines' Fetch settings (baselines/her/experiment/config.py): rollout_batch_size 2 (episodes per cycle, per MPI
# worker: one worker here), n_batches 40 (updates per cycle) of batch_size 256; gamma 1 - 1/T = 0.98 for the 50-step
# episodes (her.yaml's default). goals=env: the env draws its own goals, as baselines trains, and needs no
# targets_file: the coverage is measured on n_eval_target goals the env draws itself (seeded by eval_seed).
#   python recipes/her.py config=recipes/configs/her_fetch.yaml                       # FetchReach-v4
#   python recipes/her.py config=recipes/configs/her_fetch.yaml env=FetchPush-v4 cycles=2000
base: her.yaml
env: FetchReach-v4
goals: env
n_envs: 2               # baselines' rollout_batch_size; with 10 per cycle FetchReach's coverage swung 0.48-0.76
updates: 40             # baselines' n_batches
batch_size: 256
buffer_size: 200000     # a FetchReach run stores 10,000 transitions; checkpoints dump the whole storage
cycles: 100             # 100 x 2 episodes x 50 steps = 10,000 env steps (baselines' FetchReach epoch: 10 cycles)
eval_every: 5
n_eval_target: 50
checkpoint_every: 25
