"""`evogen-analyze`: what a person wants after a run or a sweep, read from the run files only.

Every module reads runs through `evogen_dist.runlog.open_run` (the only owner of the HDF5
layout) and rebuilds what it needs of the creature from the file itself (model_xml, assets,
init_qpos, the config YAML), so a run can be analysed on a machine that has no creature file.

    runs.py      open runs, choose a candidate, find the runs of a sweep, flatten configs
    body.py      the creature as the file describes it: model, legs, root, size, mass
    replay.py    the paper's test: continue a candidate's signals for ~60 s in the Simulator
    summary.py   `summary`: one run in a screenful
    figures.py   `figures`: convergence (Fig. 5), terms and sigma, trajectories (Fig. 4),
                 the signal family (Fig. 2 and 3)
    compare.py   `compare`: runs side by side, grouped by the config values that differ
    render.py    `video`: offscreen frames (EGL or OSMesa), mp4 / gif / filmstrip
    view.py      `view`: MuJoCo's interactive viewer
    watch.py     `watch`: follow a live run in the terminal
    cli.py       the argparse front end; bad input is one line and exit code 2
"""
