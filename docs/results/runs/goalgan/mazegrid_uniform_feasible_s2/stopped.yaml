iteration: 39
env_steps: 4387500
rule: both coverages within 0.05 for 20 iterations
