# CMA-ES (pycma). The genome lives in [0, 1]; sigma0 is a fraction of every search interval.
popsize: 24
sigma0: 0.25
x0: 0.5
max_generations: 100
max_evaluations: null
tolfun: 1.0e-11
tolx: 1.0e-11
max_wall_time: null
restarts: 0
