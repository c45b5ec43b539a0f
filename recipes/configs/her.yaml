# DDPG + HER with a choice of initial-goal proposer. Defaults: OpenAI baselines' HER (baselines/her/experiment/config.py;
# Plappert et al. 2018, "Multi-Goal Reinforcement Learning", arXiv:1802.09464), polyak adapted below.
# Override any entry on the command line: python recipes/her.py goals=targets seed=3 cycles=50
env: crossgrid          # crossgrid | mazegrid | a gymnasium GoalEnv id (then give targets_file)
targets_file: null      # gymnasium ids: torch file of a [m, goal_dim] tensor or {train: ..., validation: ...}
horizon: null           # gymnasium ids: episode length, default the env spec's max_episode_steps
env_kwargs: null        # gymnasium ids: gymnasium.make kwargs of the training and evaluation envs
uniform_env_kwargs: null  # gymnasium ids with unbounded goals: gymnasium.make kwargs of the env whose goals HER Uniform uses
goals: directed         # directed | directed_prio | targets | l2 | uniform_box | uniform_feasible | uniform (gym ids)
                        # | env (gym ids) | mega | omega | vds | currot
seed: 0
out: null               # default: results/her/<env>_<goals>_s<seed>

# collection: one cycle = n_envs episodes collected in parallel, then `updates` gradient steps
n_envs: 10
workers: 1              # gymnasium ids: collection processes (a ParallelEnv of that many GoalEnvBatch); 1: in-process
collector: env          # env: one Collector in this process over the env (a ParallelEnv when workers > 1);
                        # multisync (gymnasium ids): TorchRL's MultiSyncCollector, `workers` processes each stepping
                        # n_envs / workers envs with a copy of the policy, goals proposed here (dcg.collectors)
device: cpu             # cpu | cuda | cuda:<i>: envs' tensors, replay storage and networks (proposers stay on the CPU)
cycles: 100
updates: 40
batch_size: 256
buffer_size: 1000000
relabel: {strategy: future, k: 4}

# networks and optimisation
hidden: [256, 256, 256]
activation: relu        # relu | tanh
lr_actor: 0.001
lr_critic: 0.001
polyak: 0.9987          # target = polyak * target + (1 - polyak) * online after every update (0.9987^40 = 0.95:
                        # baselines' 0.95 once per cycle of 40 updates)
action_l2: 1.0
gamma: null             # default 1 - 1 / horizon
clip_obs: 5.0
layer_norm: false       # true: LayerNorm after every hidden layer's Linear, before its activation (spitis/mrl)

# exploration
random_prob: 0.3
noise_std: 0.2
random_steps: 0         # every action uniformly random for the first random_steps env steps (spitis/mrl)
warm_up: 0              # no update until more env steps than warm_up were stored (spitis/mrl)

# directed goal proposers
eps: 0.2                # probability of a training target as initial goal (directed, directed_prio)
n_targets: 100          # training targets drawn from the target region (grids)
discriminator: {hidden: [64, 64], lr: 0.001, steps: 100, pretrain_steps: 300, pretrain_rollouts: 10}

# MEGA and OMEGA (Pitis et al. 2020; spitis/mrl experiments/mega/train_mega.py and its config defaults): achieved goals
# sampled per reset env, KDE samples and bandwidth (standardised units), the first reachability cutoff (-steps);
# OMEGA's mixing offset beta and its desired-goal (target) samples
mega: {candidates: 100, kde_samples: 10000, bandwidth: 0.1, initial_cutoff: -3.0}
omega: {beta: -3.0, desired_samples: 1000}
# VDS (Zhang et al. 2020; zzyunzhi/vds baselines/her/experiment/config.py): candidates per reset env, Q-functions in
# the ensemble (the agent's hidden layers), their learning rate, TD steps per cycle, batch per member, target polyak
vds: {candidates: 1000, ensemble: 3, lr: 0.001, steps: 100, batch_size: 1000, polyak: 0.95}
# CURROT (Klink et al. 2022; psclklnk/currot's maze: 500 particles, perf_lb 0.8 on the success, 50 episodes per update;
# epsilon 1.5 for a goal box 18 wide, here scaled to the grids' box of width 2: (sqrt(1.5) * 2 / 18)^2 = 0.0185)
currot: {particles: 500, perf_lb: 0.8, epsilon: 0.0185, episodes_per_update: 50}

# evaluation, logging, checkpoints
eval_every: 5           # cycles
n_eval_space: 100
n_eval_target: 50
eval_seed: 1234
checkpoint_every: 10    # cycles
keep_checkpoints: 2     # checkpoint/ and the one before: a resume falls back on it if the newest is damaged
wandb: false
wandb_mode: offline
progress: true
commit: null            # the commit of the code that made the run: recorded in config.yaml, not read
