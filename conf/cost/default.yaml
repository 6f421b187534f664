# Eq. 5: C = w_d / max(d, d_min) + w_j j + w_b b, plus energy (cost of transport), target speed,
# drift, heading and turn-rate terms (energy, speed and turn off at 0). Units and definitions:
# evogen_dist/cost.py.
# Drift and heading keep gaits straight over the 60 s test, not only over the learning episode.
w_distance: 1.0
d_min: 0.02
w_jump: 1.0
jump_margin: 0.05
w_fall: 10.0
fall_height: 0.5
fall_tilt_deg: 60.0
w_energy: 0.0
target_speed: null
w_speed: 0.0
w_drift: 0.5
w_heading: 1.0
w_turn: 0.0  # s/rad, per rad/s of steady turn; 5 to 20 made gaits straighter but slower
failure_cost: 1000.0
