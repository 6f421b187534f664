name: gallop_transverse
