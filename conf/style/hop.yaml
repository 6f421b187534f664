name: hop
