# FetchPush-v4, plain HER (goals=env) at the settings of spitis/mrl's DDPG + HER benchmark, the anchor of dcg's Fetch
# manipulation runs: experiments/benchmarks/her.txt runs experiments/benchmarks/train_her.py with --num_envs 8 and
# --her future_4 (the "DDPG w/ HER" curve of experiments/benchmarks/plots/robotics_fetch_push.png), on
# best_slide_config() of mrl/configs/continuous_off_policy.py (which builds on protoge_config()). Entries marked
# "train_her.py", "best_slide" or "protoge" come from there. mrl updates during its episodes, one DDPG step every
# optimize_every=2 env steps counted over all envs; dcg collects a cycle of n_envs whole episodes, then updates: the
# same ratio of updates to env steps, in bursts of 200.
#   python recipes/her.py config=recipes/configs/her_fetch_push.yaml seed=1
#   python recipes/her.py config=recipes/configs/her_fetch_push.yaml seed=1 cycles=20 warm_up=0   # a smoke test
base: her.yaml
env: FetchPush-v4
goals: env              # the env draws its own goals, as mrl trains (standard HER)
n_envs: 8               # her.txt: --num_envs 8
cycles: 1250            # 1250 x 8 episodes x 50 steps = 500,000 env steps (train_her.py's default max_steps: 1e6)
updates: 200            # best_slide: optimize_every 2 -> 8 x 50 / 2 = 200 updates per cycle of 400 env steps
batch_size: 2000        # protoge: batch_size 2000
buffer_size: 500000     # best_slide: replay_size 2.5e6, never filled within 500,000 steps: the same contents
relabel: {strategy: future, k: 4}  # her.txt: --her future_4 (4 / (1 + 4) = 0.8 of a batch relabelled)

hidden: [512, 512, 512] # train_her.py: --layers default (512, 512, 512)
layer_norm: true        # train_her.py: FCBody(..., nn.LayerNorm): Linear, LayerNorm, activation
activation: relu        # best_slide: activ relu
lr_actor: 0.001         # protoge: actor_lr 1e-3
lr_critic: 0.001        # protoge: critic_lr 1e-3
polyak: 0.99488         # protoge / best_slide: target_network_update_frac 0.05 every target_network_update_freq 10
                        # updates; dcg updates the targets after every update: 0.99488^10 = 0.95
action_l2: 0.01         # best_slide: action_l2_regularization 1e-2 (on the mean squared action in [-1, 1])
gamma: 0.98             # protoge: gamma 0.98; the critic's targets clipped to [-1 / (1 - gamma), 0] = [-50, 0]
                        # (train_her.py sets clip_target_range so; dcg's recipe always clips to this range)
clip_obs: 5.0           # mrl/modules/normalizer.py MeanStdNormalizer: clip_after 5

noise_std: 0.1          # protoge: action_noise 0.1 (Gaussian, times max_action 1)
random_prob: 0.2        # best_slide: eexplore 0.2, a uniformly random action instead of the noisy one
random_steps: 10000     # best_slide: initial_explore 10000, random actions until the buffer holds 10,000 steps
warm_up: 5000           # best_slide: warm_up 5000, no update until the buffer holds more than 5,000 steps

# evaluation: mrl tests max(3 x 8, 10) = 24 episodes every epoch_len 5,000 steps (train_her.py); dcg measures the
# deterministic policy's success on 50 goals the env draws itself (eval_seed) every 10 cycles = 4,000 env steps
eval_every: 10
n_eval_target: 50
checkpoint_every: 50    # 20,000 env steps
