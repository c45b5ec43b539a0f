iteration: 24
env_steps: 2700000
rule: both coverages within 0.05 for 20 iterations
