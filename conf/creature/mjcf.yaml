# Bring your own creature: creature=mjcf creature.path=FILE.xml
# The file needs a free-floating root and hinge joints; <include>, meshes and motor actuators
# are fine (hinges get position servos with the shared gains below). Legs for sharing=mirrored
# are found from the kinematic tree, or listed here: legs: {front_left: [hip, knee], ...}.
name: mjcf
path: ???
legs: null
