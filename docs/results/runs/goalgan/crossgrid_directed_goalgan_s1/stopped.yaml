iteration: 69
env_steps: 7762500
rule: both coverages within 0.05 for 20 iterations
