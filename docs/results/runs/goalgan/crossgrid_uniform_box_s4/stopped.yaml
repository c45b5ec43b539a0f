iteration: 27
env_steps: 3037500
rule: both coverages within 0.05 for 20 iterations
