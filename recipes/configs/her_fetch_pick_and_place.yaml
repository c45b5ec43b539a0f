# FetchPickAndPlace-v4, plain HER (goals=env) at the settings of spitis/mrl's DDPG + HER benchmark: the same
# command as FetchPush's in experiments/benchmarks/her.txt (--num_envs 8 --her future_4, the "DDPG w/ HER" curve of
# experiments/benchmarks/plots/robotics_fetch_pickplace.png), so every entry is her_fetch_push.yaml's (see there
# for the sources) but the env.
#   python recipes/her.py config=recipes/configs/her_fetch_pick_and_place.yaml seed=1
base: her_fetch_push.yaml
env: FetchPickAndPlace-v4
