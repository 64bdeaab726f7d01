"""Time-of-day lighting shared by the backends, and per-sequence lighting states.

``time_of_day`` in [0, 1) runs from early morning to evening; the sun never sets fully, so
every sequence stays exposed. Colours are linear RGB.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError


def sun_height(time_of_day: float) -> float:
    """sin(elevation) of the sun, in (0.45, 1]."""
    return float(np.sin(np.pi * (0.15 + 0.7 * time_of_day)))


def light_scale(time_of_day: float) -> tuple[float, np.ndarray]:
    """Raster backend: intensity factor and RGB tint of the key lights."""
    sun = sun_height(time_of_day)
    warm = 1.0 - sun
    return 0.5 + 0.8 * sun, np.array([1.0, 1.0 - 0.25 * warm, 1.0 - 0.5 * warm])


def sun_direction(time_of_day: float) -> np.ndarray:
    """Unit vector the sunlight travels along (world z up); azimuth sweeps east -> west."""
    el = np.arcsin(sun_height(time_of_day)) * 0.75  # lower arc: long shadows in the morning/evening
    az = np.radians(100.0 + 160.0 * time_of_day)
    to_sun = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return -to_sun


def daylight_colour(time_of_day: float) -> np.ndarray:
    """Sun colour: white at noon, warm at low sun."""
    warm = 1.0 - sun_height(time_of_day)
    return np.array([1.0, 1.0 - 0.35 * warm, 1.0 - 0.7 * warm])


def sky_colour(base_rgb, time_of_day: float) -> np.ndarray:
    """Sky radiance: the scene's sky colour at noon, dimmer and warmer at low sun."""
    s = sun_height(time_of_day)
    warm = np.array([1.0, 0.8, 0.6])
    return np.asarray(base_rgb, dtype=np.float64) * (0.35 + 0.65 * s) * (warm + (1 - warm) * s)


@dataclass(frozen=True)
class SequenceLighting:
    """Lighting state of one recording session."""

    time_of_day: float
    lamp_factor: float = 1.0  # indoor lamps: 0 = off, 1 = full
    exposure_ev: float = 0.0  # camera exposure offset of the session

    def as_dict(self) -> dict:
        return {"time_of_day": self.time_of_day, "lamp_factor": self.lamp_factor, "exposure_ev": self.exposure_ev}

    @classmethod
    def coerce(cls, value) -> SequenceLighting:
        """A ``SequenceLighting`` as given, or from the dict ``dataset.json`` stores per sequence
        (``as_dict``'s keys; ``time_of_day`` required, the others default). Anything else is a
        ``ConfigError`` saying what to pass."""
        if isinstance(value, cls):
            return value
        keys = ("time_of_day", "lamp_factor", "exposure_ev")
        if isinstance(value, dict) and "time_of_day" in value and set(value) <= set(keys):
            try:
                return cls(**{k: float(v) for k, v in value.items()})
            except (TypeError, ValueError):
                pass
        raise ConfigError(
            f"lighting must be a SequenceLighting or a dict with keys {list(keys)} (time_of_day required, "
            f"numbers), as dataset.json stores per sequence; got {value!r}"
        )


def draw_lighting(time_of_day: float, render_cfg, rng: np.random.Generator) -> SequenceLighting:
    """Per-sequence lamp state and exposure offset from the config's ranges."""
    p, s = render_cfg.path, render_cfg.sensor
    lamp = float(rng.uniform(*p.lamp_dimming))
    if rng.random() < p.lamps_off_probability:
        lamp = 0.0
    ev = float(rng.normal(0.0, s.exposure_jitter_ev)) if s.exposure_jitter_ev > 0 else 0.0
    return SequenceLighting(float(time_of_day), lamp, ev)
