iteration: 51
env_steps: 5737500
rule: both coverages within 0.05 for 20 iterations
