# evogen-dist: the composed config. Override anything on the command line, e.g.
#   evogen-dist creature=hexapod sharing=mirrored seed=3 optimizer.popsize=32
# Schema (types, units, allowed values): evogen_dist/config.py.
defaults:
  - schema
  - creature: quadruped
  - sharing: per_joint
  - style: none
  - _self_

seed: 0
resume: null  # path of a run file to continue

# Every default, unit and allowed value is written once, in the schema (evogen_dist/config.py);
# the group files creature/ and sharing/ hold only what their choice changes.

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
      Public overrides: seed, creature, sharing, style (trot, pace, tripod, ...),
      feedback.law (reflex, open_loop; default by_creature: reflex for the quadruped and
      biped_ball, open_loop for the hexapod and creature=mjcf), optimizer.popsize,
      optimizer.max_generations, sim.duration (s per learning episode), run.path (the HDF5
      file), resume=PATH.
    footer: |
      Exit codes: 0 finished, 1 evaluation failed, 2 bad input, 75 interrupted (resumable).
      The composed config, interpolations resolved: evogen-dist --cfg job --resolve
      Analyse a run with: evogen-analyze summary RUN.h5
  job_logging:
    formatters:
      simple:
        format: "[%(asctime)s] %(message)s"
        datefmt: "%H:%M:%S"
