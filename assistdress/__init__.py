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
their AVX2 versions on AVX-512 machines (``NPY_DISABLE_CPU_FEATURES``, unless already set,
whether or not ``OPENBLAS_CORETYPE`` was): numpy picks AVX-512 loops where the CPU has
them, and those round differently too. Why this pin
exists: the 300-triangle robe's full queue (a chaotic case of the fast suite), recorded on
an earlier machine here (the AVX-512 Xeon of session 7's notes), ended with the right arm
54% in there and 0% on an AVX2-only EPYC, with the OpenBLAS pin on both, at the same
commit. That numpy's loops were the difference was confirmed in session 38 on an AVX-512
EPYC, whose environment presets ``OPENBLAS_CORETYPE`` (which then skipped numpy's pin):
with the numpy pin the case matched its baseline (docs/regress.md).
"""

from __future__ import annotations

import os
import platform
import sys
import warnings


def _pin_blas_kernels() -> None:
    """Pin OpenBLAS and numpy's loops to AVX2, each unless its own variable is set (a
    preset ``OPENBLAS_CORETYPE`` must not skip numpy's pin: see the module's docstring)."""
    flags = cpuinfo("flags").split()
    if not ("avx2" in flags and "fma" in flags):
        return
    wanted = {}
    if "OPENBLAS_CORETYPE" not in os.environ:
        wanted["OPENBLAS_CORETYPE"] = "Haswell"
    if "NPY_DISABLE_CPU_FEATURES" not in os.environ:
        wanted["NPY_DISABLE_CPU_FEATURES"] = _numpy_avx512_features()
    if not wanted:
        return
    if "numpy" in sys.modules:
        warnings.warn(
            "assistdress was imported after numpy: OpenBLAS and numpy have already chosen "
            "their kernels for this CPU, so runs in this process may differ from the "
            "assistdress command's (import assistdress first, or set "
            + " and ".join(f"{k}={v!r}" for k, v in wanted.items())
            + " before starting Python)",
            RuntimeWarning,
            stacklevel=3,
        )
        return
    os.environ.update(wanted)


def cpuinfo(key: str) -> str:
    """The value of the first ``key`` line of ``/proc/cpuinfo`` on x86-64 ("" elsewhere,
    or where it cannot be read)."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return ""
    try:
        with open("/proc/cpuinfo") as f:
            line = next((ln for ln in f if ln.split(":")[0].strip() == key), "")
    except OSError:
        return ""
    return line.partition(":")[2].strip()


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
