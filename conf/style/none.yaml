# No style: the legs' phase offsets are searched from the optimizer's x0 like every entry.
# style=NAME (a file here) sets them to a footfall pattern, as the CMA-ES start
# (style.mode=prior, the default) or fixed (style.mode=constraint): evogen_dist/styles.py.
name: none
