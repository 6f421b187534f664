# Every actuated joint learns its own a, omega, theta, lambda (one omega shared by default).
mode: per_joint
free: [a, omega, theta, lambda]
fixed: {}
shared_omega: true
# Search from the mirrored gait: each joint of a copied leg has its own deviation from it,
# held at zero for the first prior_fraction of the generations (the mirrored search), then
# searched with prior_scale times the step reached (prior: none is the plain per-joint genome).
prior: mirrored
prior_fraction: 0.6
prior_scale: 0.2
reference_leg: null
phase: learned
phase_offsets: {}
