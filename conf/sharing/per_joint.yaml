# Every actuated joint learns its own a, omega, theta, lambda (one omega shared by default),
# searched from the mirrored gait: each joint of a copied leg has its own deviation from it,
# held at zero for the first prior_fraction of the generations (the mirrored search), then
# searched with prior_scale times the step reached (prior: none is the plain per-joint genome).
mode: per_joint
prior: mirrored
