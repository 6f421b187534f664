# evogen-dist: the composed config. Override anything on the command line, e.g.
#   evogen-dist creature=hexapod sharing=mirrored seed=3 optimizer.popsize=32
# Schema (types, units, allowed values): evogen_dist/config.py.
defaults:
  - schema
  - creature: quadruped
  - sharing: per_joint
  - cost: default
  - sim: default
  - optimizer: default
  - _self_

seed: 0
resume: null  # path of a run file to continue

# The run's gait: the lowest-cost of its 16 best candidates that, for 60 s from every perturbed
# start of the learning episodes, never falls and keeps its heading (the 60 s test's limits).
validation:
  candidates: 16
  seconds: 60.0
  max_drift_ratio: 0.25
  max_yaw_deg: 45.0

run:
  path: runs/${creature.name}-${sharing.mode}-seed${seed}.h5
  overwrite: false

hydra:
  job:
    name: evogen-dist
    chdir: false
  help:
    app_name: evogen-dist
    header: |
      evogen-dist: EvoGen gaits for imaginary creatures. Every joint tracks a periodic signal
      (magnitude a, frequency omega, phase theta, impulse shape lambda) with a PD servo in
      MuJoCo; CMA-ES learns the signals. Run it on one rank or under mpirun / srun:
        mpirun -n 2 evogen-dist creature=hexapod sharing=mirrored seed=1
      Public overrides: seed, creature, sharing, optimizer.popsize, optimizer.max_generations,
      sim.duration (s per learning episode), run.path (the HDF5 file), resume=PATH.
    footer: |
      Exit codes: 0 finished, 1 evaluation failed, 2 bad input, 75 interrupted (resumable).
      Analyse a run with: evogen-analyze summary RUN.h5
  job_logging:
    formatters:
      simple:
        format: "[%(asctime)s] %(message)s"
        datefmt: "%H:%M:%S"
