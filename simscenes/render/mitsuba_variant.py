"""Select mitsuba's variant once per process."""
from __future__ import annotations

import os

_CHOSEN: str | None = None
VECTOR_VARIANTS = ("llvm_ad_rgb", "cuda_ad_rgb")


def set_vector_variant() -> str:
    """Set a vectorised mitsuba variant (``SIMSCENES_MITSUBA_VARIANT`` overrides; llvm default).

    Ray-cast ground truth needs a vectorised variant; llvm needs libLLVM (Debian: libllvm19).
    """
    global _CHOSEN
    import mitsuba as mi

    wanted = os.environ.get("SIMSCENES_MITSUBA_VARIANT", "llvm_ad_rgb")
    if wanted not in VECTOR_VARIANTS:
        raise ValueError(f"SIMSCENES_MITSUBA_VARIANT={wanted!r}: ground truth needs one of {VECTOR_VARIANTS}")
    if _CHOSEN == wanted:
        return wanted
    try:
        mi.set_variant(wanted)
    except Exception as err:  # drjit raises ImportError/RuntimeError when libLLVM/CUDA is absent
        raise RuntimeError(
            f"mitsuba variant {wanted} is unavailable ({err}). For llvm install Debian's libllvm19 "
            "(`apt-get install libllvm19`) or point DRJIT_LIBLLVM_PATH at libLLVM.so.19.1") from None
    _CHOSEN = wanted
    return wanted
