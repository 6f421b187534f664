name: gallop_rotary
