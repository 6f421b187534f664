# Bring your own creature: creature=mjcf creature.path=FILE.xml
# The file needs a free-floating root and hinge joints; <include>, meshes, tendons and actuators
# are fine (hinges get position servos as strong as the file's actuators, else with the shared
# gains; search intervals from the shape). Legs for sharing=mirrored are found from the
# kinematic tree, or listed here: legs: {front_left: [hip, knee], ...}.
name: mjcf
path: ???
legs: null
