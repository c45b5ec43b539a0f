# PPO with GoalGAN, Directed GoalGAN or uniform goals (thesis section 4.1). Thesis defaults but the GAN's training
# length (the reference's). Any entry can be overridden on the command line:
#   python recipes/goalgan.py method=directed_goalgan env=mazegrid iterations=30
env: crossgrid          # crossgrid | mazegrid | (uniform, targets only) a gymnasium GoalEnv id, with targets_file
targets_file: null      # gymnasium ids: torch file of a [m, goal_dim] tensor or {train: ..., validation: ...}
method: goalgan         # goalgan | directed_goalgan | uniform_box | uniform_feasible | targets | uniform (gym ids)
seed: 0
out: null               # default: results/goalgan/<env>_<method>_s<seed>

# curriculum: one iteration trains `trials` PPO batches, each one episode per goal of the iteration's goal set
iterations: 100
stop_on_plateau: null   # iterations: stop once both coverages stayed within plateau_tolerance for this long (null: never)
plateau_tolerance: 0.05 # the largest spread (max - min) of a flat coverage curve (a run at 0.96-1.00 whole-space
                        # coverage, MazeGrid directed_goalgan seed 0, spreads 0.04 over 20 iterations)
goals_per_iteration: 150
trials: 5
new_fraction: 0.7       # GAN goals : replayed goals = 70 : 30
r_min: 0.1              # success rate <= r_min: too hard; >= r_max: mastered; in between: intermediate
r_max: 0.9
noise_std: 0.1          # Gaussian noise on generated goals, in half-widths of the goal box (published 0.5 of 5, maze id 0; 0.071 in maze 11)
min_distance: 0.06      # goal buffer's minimum distance, in half-widths (published 0.3 of 5, maze id 0; 0.043 in maze 11)
gan: {iterations: 300, batch_size: 64, pretrain_iterations: 300, disc_slope: 0.2, tanh_span: 1.0}  # reference: 300, 64, 300, 0.1, 0.5
                        # (the thesis: 3000 of 32; on MazeGrid 4 of 5 seeds reached the target with 300 x 64, 2 of 5
                        # with 3000 x 32 in 30 iterations: docs/results.md)
pretrain_rollouts: 100  # rollouts from the start whose states pretrain the GAN (and discriminator)
pretrain_steps: 50      # steps of each (the reference: about 10,000 states of horizon-length rollouts)
pretrain_policy: random # random actions | policy: the initial policy towards uniform box goals (the reference)
store: mastered         # what the goal buffer keeps: mastered (the thesis) | intermediate (the reference)
on_policy_states: 0     # per iteration, states of the policy's rollouts to uniform box goals added to the buffer (reference 10000)
eps: 0.75               # directed_goalgan: share of best-rated goals
num_candidates: null    # directed_goalgan: goals generated to select from, default 2 * goals_per_iteration
n_targets: 100          # training targets drawn from the target region
discriminator: {hidden: [64, 64], lr: 0.001, steps: 100}   # steps: per fit, pretraining included

# PPO (OpenAI baselines ppo2's MuJoCo defaults), a 2 x 64 policy and value net
policy_scale: learned   # learned (state-independent) | a fixed std, e.g. 1.0 (the reference: learn_std=False)
hidden: [64, 64]
lr: 0.0003
gamma: 0.99
lmbda: 0.95
clip_epsilon: 0.2
epochs: 10
minibatches: 32         # per PPO batch of goals_per_iteration episodes
entropy_coef: 0.0
critic_coef: 0.5
max_grad_norm: 0.5
reward_offset: 1.0      # the env's reward is 0 on success and -1 otherwise; PPO learns from the shifted 1 / 0
clip_obs: 5.0
ppo_loss: tanh_normal   # dcg's TanhNormalPPOLoss on plain tensors | torchrl: ClipPPOLoss (the same steps, bit for bit; slower)
device: cpu             # cpu | cuda | cuda:<i>: envs, networks and PPO there; the proposers (GAN, discriminator) on the CPU

# evaluation, logging, checkpoints
eval_every: 3           # iterations
n_eval_space: 100
n_eval_target: 50
eval_seed: 1234
checkpoint_every: 3     # iterations
keep_checkpoints: 2     # checkpoint/ and the one before: a resume falls back on it if the newest is damaged
wandb: false
wandb_mode: offline
progress: true
commit: null            # the commit of the code that made the run: recorded in config.yaml, not read
