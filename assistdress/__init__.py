"""assistdress package.

Importing it pins OpenBLAS (numpy's and scipy's linear algebra) to its Haswell (AVX2)
kernels on x86-64 machines that have AVX2, unless ``OPENBLAS_CORETYPE`` is already set.
OpenBLAS otherwise picks kernels for the CPU it finds, and the AVX-512 ones round
differently in the last bits; a dressing simulation is chaotic, so those bits grow into
different runs: the same scenario and seed dressed both arms of the 300-triangle robe on
an AVX2 machine and not on an AVX-512 one. With the pin the same seed gives the same
metrics on both (the stored regression baselines pass on each). It takes effect only when
this package is imported before numpy, as the ``assistdress`` command and the test suite
do; imported after numpy it warns and pins nothing (a script that imports ``planners``
or numpy first runs on the CPU's own kernels, and its runs are not comparable with the
command's); :func:`blas_kernels` says what is in force.

For the same reason it keeps numpy's own vectorised loops (exp, sin, ... on arrays) to
their AVX2 versions (``NPY_DISABLE_CPU_FEATURES``, unless already set): numpy picks
AVX-512 loops where the CPU has them, and those round differently too. Why this pin
exists: the 300-triangle robe's full queue (a chaotic case of the fast suite), recorded on
an earlier machine here (the AVX-512 Xeon of session 7's notes), ended with the right arm
54% in there and 0% on an AVX2-only EPYC, with the OpenBLAS pin on both, at the same
commit. That numpy's loops were the difference is likely but unchecked (no AVX-512
machine was at hand to run it on).
"""

from __future__ import annotations

import os
import platform
import sys
import warnings


def _pin_blas_kernels() -> None:
    if "OPENBLAS_CORETYPE" in os.environ:
        return
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line for line in f if line.startswith("flags")), "").split()
    except OSError:
        return
    if "avx2" in flags and "fma" in flags:
        if "numpy" in sys.modules:
            warnings.warn(
                "assistdress was imported after numpy: OpenBLAS has already chosen its "
                "kernels for this CPU, so runs in this process may differ from the "
                "assistdress command's (import assistdress first, or set "
                "OPENBLAS_CORETYPE=Haswell before starting Python)",
                RuntimeWarning,
                stacklevel=3,
            )
            return
        os.environ["OPENBLAS_CORETYPE"] = "Haswell"
        os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", _numpy_avx512_features())


def _numpy_avx512_features() -> str:
    """numpy's names for its AVX-512 loop groups (as of numpy 2.3; earlier versions named
    them one by one), found without importing numpy."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        major, minor = (int(x) for x in version("numpy").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        return ""
    if (major, minor) >= (2, 3):
        return "X86_V4 AVX512_ICL AVX512_SPR"
    return "AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR"


_pin_blas_kernels()


def blas_kernels() -> str:
    """The OpenBLAS kernels requested for this process (``OPENBLAS_CORETYPE``), or
    ``"auto"`` when OpenBLAS picks them for the CPU."""
    return os.environ.get("OPENBLAS_CORETYPE", "auto")
