iteration: 42
env_steps: 4725000
rule: both coverages within 0.05 for 20 iterations
