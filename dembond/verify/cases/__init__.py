"""The verification cases; importing this package registers them (dembond/verify/case.py)."""

from . import chung_ooi, bonds, convergence, specimen  # noqa: F401
