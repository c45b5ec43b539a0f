action_l2: 0.0
activation: tanh
batch_size: 256
buffer_size: 200000
checkpoint_every: 10
clip_obs: 5.0
collector: env
commit: 9a19622d3aec4d00936ab50b5f0ae13dcc794e6d
currot:
  episodes_per_update: 50
  epsilon: 0.0185
  particles: 500
  perf_lb: 0.8
cycles: 80
device: cpu
discriminator:
  hidden:
  - 64
  - 64
  lr: 0.001
  pretrain_rollouts: 10
  pretrain_steps: 300
  steps: 100
env: crossgrid
env_kwargs: null
eps: 0.2
eval_every: 5
eval_seed: 1234
gamma: 0.98
goals: directed_prio
hidden:
- 64
- 64
horizon: null
keep_checkpoints: 2
lr_actor: 0.001
lr_critic: 0.001
mega:
  bandwidth: 0.1
  candidates: 100
  initial_cutoff: -3.0
  kde_samples: 10000
n_envs: 10
n_eval_space: 100
n_eval_target: 50
n_targets: 100
noise_std: 0.2
omega:
  beta: -3.0
  desired_samples: 1000
out: results/confirm/grid_her/crossgrid_directed_prio_s1027
polyak: 0.995
progress: false
random_prob: 0.3
relabel:
  k: 4
  strategy: future
seed: 1027
targets_file: null
uniform_env_kwargs: null
updates: 200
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
