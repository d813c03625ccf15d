"""What kind of machine the tests run on, as far as the last bits of a result depend on it.

numpy picks SIMD kernels by the CPU's features (``X86_V3`` = AVX2, ``X86_V4`` = AVX-512; with
AVX-512 some float64 functions use other implementations) and OpenBLAS picks its kernels by
the CPU model: results equal to ~1e-16 relative, not to the bit. A seeded metaheuristic's path
amplifies such a difference (it compares candidates' objective values), so a stored result of a
seeded run is reproducible to the bit on a machine of the same kind only. Measured: the
round-1 planner's (commit c451d18) paper case on session 4's Intel Xeon @ 2.0 GHz (its SIMD
level was not recorded) and on an AVX2 AMD EPYC: per-joint TFHO durations differ by up to 2.2e-6
relative, totals by 8e-11; the deterministic parts (closed forms, the reference solver,
TOPP-RA) agree to their tolerances.
"""

from __future__ import annotations

import platform


def machine_kind() -> str:
    """e.g. ``"x86_64 X86_V3 openblas:Haswell"``: the architecture, numpy's best SIMD level
    found on this CPU, and the BLAS libraries' kernel families (threadpoolctl)."""
    import scipy.linalg  # noqa: F401 - loads scipy's BLAS too, so the answer is the same always
    from threadpoolctl import threadpool_info

    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as feats
    levels = [k for k in ("X86_V4", "X86_V3", "X86_V2") if feats.get(k)]
    simd = levels[0] if levels else ",".join(sorted(k for k, v in feats.items() if v)) or "none"
    blas = sorted(
        {
            f"{i['internal_api']}:{i.get('architecture') or '?'}"
            for i in threadpool_info()
            if i.get("user_api") == "blas"
        }
    )
    return " ".join([platform.machine(), simd, *blas])
