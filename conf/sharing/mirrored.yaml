# One leg is learned; the other legs copy its signals with a learned per-leg phase offset
# (phase: fixed with phase_offsets: {leg: rad} for the paper's fixed shift). Mirrored joint
# axes (left vs right) flip the copied signal.
mode: mirrored
