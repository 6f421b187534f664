# Physics and the learning episode (seconds). The paper learns "over a few seconds".
timestep: 0.004  # s; 4 ms leaves room for the robust objective below
duration: 4.0
early_stop: true
check_interval: 0.5
threads: 1
extra_durations: []
perturbations: 2  # worst of the nominal start and 2 perturbed ones: straighter 60 s gaits
perturbation_scale: 0.3
perturbation_seed: 1
aggregate: worst
