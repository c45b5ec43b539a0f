iteration: 48
env_steps: 5400000
rule: both coverages within 0.05 for 20 iterations
