"""evogen-dist: EvoGen (Rabbani, Ubisoft La Forge) gaits on an MPI evolution cluster.

Kept free of heavy imports: the command-line entry point pins BLAS threads before numpy loads.
"""

__version__ = "0.1.0"
