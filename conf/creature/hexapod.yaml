# A hexapod: six legs, front, middle and hind pairs.
name: hexapod
kp_scale: 8.0  # sprawled legs carry large torques relative to the low height
