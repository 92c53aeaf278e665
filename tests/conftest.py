"""Imported by pytest before any test module: importing ``assistdress`` first pins the
BLAS kernels (see ``assistdress/__init__.py``) before numpy loads, so that simulation
tests give the same numbers on every x86-64 machine."""

import assistdress  # noqa: F401
