iteration: 33
env_steps: 3712500
rule: both coverages within 0.05 for 20 iterations
