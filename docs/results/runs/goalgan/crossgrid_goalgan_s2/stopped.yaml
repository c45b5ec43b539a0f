iteration: 30
env_steps: 3375000
rule: both coverages within 0.05 for 20 iterations
