iteration: 60
env_steps: 6750000
rule: both coverages within 0.05 for 20 iterations
