action_l2: 1.0
activation: relu
batch_size: 128
buffer_size: 1000000
checkpoint_every: 5
clip_obs: 5.0
collector: env
currot:
  episodes_per_update: 50
  epsilon: 0.0185
  particles: 500
  perf_lb: 0.8
cycles: 100
device: cpu
discriminator:
  hidden:
  - 64
  - 64
  lr: 0.001
  pretrain_rollouts: 10
  pretrain_steps: 300
  steps: 100
env: dcg/HandReachThumbsUp-v0
env_kwargs: null
eps: 0.2
eval_every: 1
eval_seed: 1234
gamma: null
goals: uniform
hidden:
- 256
- 256
- 256
horizon: null
keep_checkpoints: 1
lr_actor: 0.001
lr_critic: 0.001
mega:
  bandwidth: 0.1
  candidates: 100
  initial_cutoff: -3.0
  kde_samples: 10000
n_envs: 25
n_eval_space: 100
n_eval_target: 50
n_targets: 100
noise_std: 0.2
omega:
  beta: -3.0
  desired_samples: 1000
out: /work/results/her_hand200/dcg/HandReachThumbsUp-v0_uniform_s3
polyak: 0.9987
progress: false
random_prob: 0.3
relabel:
  k: 4
  strategy: future
seed: 3
targets_file: dcg/envs/data/hand_reach_thumbs_up.pt
uniform_env_kwargs: null
updates: 500
vds:
  batch_size: 1000
  candidates: 1000
  ensemble: 3
  lr: 0.001
  polyak: 0.95
  steps: 100
wandb: false
wandb_mode: offline
workers: 1
