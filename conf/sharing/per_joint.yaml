# Every actuated joint learns its own a, omega, theta, lambda (one omega shared by default).
mode: per_joint
free: [a, omega, theta, lambda]
fixed: {}
shared_omega: true
