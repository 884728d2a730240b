"""One module per QP backend; each is imported only through :mod:`solvers.registry`.

This package deliberately imports nothing, so ``import solvers`` stays free of any
solver library.
"""
