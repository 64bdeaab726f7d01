"""Choose mitsuba's variant once per process (ground truth and path tracing share it).

``auto``: ``llvm_ad_rgb`` when a working libLLVM is found (Debian 12: ``libllvm19``), else
``scalar_rgb`` with one warning. An explicit name in the config (``render.mitsuba_variant``)
or in ``SIMSCENES_MITSUBA_VARIANT`` (which wins) is used as is, and fails with a clear error
when unavailable.
"""

from __future__ import annotations

import os
import warnings

from ..errors import ConfigError, RenderError

VARIANTS = ("auto", "llvm_ad_rgb", "scalar_rgb", "cuda_ad_rgb")
ENV = "SIMSCENES_MITSUBA_VARIANT"
_CHOSEN: str | None = None


def _try(mi, name: str) -> str | None:
    """None if ``name`` works here, else the reason."""
    try:
        mi.set_variant(name)
        if name != "scalar_rgb":  # libLLVM / CUDA load lazily: run one tiny kernel
            import drjit as dr

            dr.eval(mi.Float(1.0) + 1.0)
        return None
    except Exception as err:  # drjit raises ImportError/RuntimeError when libLLVM/CUDA is absent
        return str(err)


def use_variant(requested: str = "auto") -> str:
    """Set (once) and return the process's mitsuba variant; ``SIMSCENES_MITSUBA_VARIANT`` overrides."""
    global _CHOSEN
    import mitsuba as mi

    wanted = os.environ.get(ENV) or requested
    if wanted not in VARIANTS:
        raise ConfigError(
            f"unknown mitsuba variant {wanted!r} (from {'$' + ENV if os.environ.get(ENV) else 'config'}); "
            f"use one of {VARIANTS}"
        )
    if _CHOSEN is not None:
        if wanted not in ("auto", _CHOSEN):
            raise RenderError(
                f"this process already uses mitsuba variant {_CHOSEN}; objects of two variants "
                f"cannot be mixed (asked for {wanted}): use a separate process"
            )
        return _CHOSEN
    if wanted == "auto":
        why = _try(mi, "llvm_ad_rgb")
        if why is None:
            _CHOSEN = "llvm_ad_rgb"
        else:
            warnings.warn(
                f"mitsuba llvm_ad_rgb unavailable ({why}); falling back to scalar_rgb (slower). "
                "Install Debian's libllvm19 or set DRJIT_LIBLLVM_PATH to use llvm.",
                RuntimeWarning,
                stacklevel=2,
            )
            mi.set_variant("scalar_rgb")
            _CHOSEN = "scalar_rgb"
        return _CHOSEN
    why = _try(mi, wanted)
    if why is not None:
        hint = (
            "install Debian's libllvm19 (`apt-get install libllvm19`) or point DRJIT_LIBLLVM_PATH at libLLVM.so.19.1"
            if wanted.startswith("llvm")
            else "needs an NVIDIA GPU and driver"
            if wanted.startswith("cuda")
            else ""
        )
        raise RenderError(f"mitsuba variant {wanted} is unavailable ({why}); {hint}")
    _CHOSEN = wanted
    return wanted


def is_scalar(variant: str) -> bool:
    return variant.startswith("scalar")
