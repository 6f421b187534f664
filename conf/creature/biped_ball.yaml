# The paper's imaginary biped: hip, knee and ankle per leg, a rolling ball at its rear.
name: biped_ball
foot_length: 0.1
