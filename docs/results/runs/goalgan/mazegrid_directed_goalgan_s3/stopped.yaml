iteration: 45
env_steps: 5062500
rule: both coverages within 0.05 for 20 iterations
