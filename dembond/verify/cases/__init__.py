"""The verification cases; importing this package registers them (dembond/verify/case.py)."""

from . import bonds, chung_ooi, convergence, specimen  # noqa: F401
