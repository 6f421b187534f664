# Physics and the learning episode (seconds). The paper learns "over a few seconds".
timestep: 0.002
duration: 4.0
early_stop: true
check_interval: 0.25
threads: 1
extra_durations: []
perturbations: 0
perturbation_scale: 0.3
perturbation_seed: 1
aggregate: worst
