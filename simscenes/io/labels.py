"""Label policies, applied when loading: ``observed`` (what the camera sees, occluders included),
``exclude`` (no label on occluder pixels) and ``static_map`` (the static scene behind occluders,
what a map built without them would give). GT sparsity is ``io/sparsity/``.
"""

from __future__ import annotations

from ..errors import ConfigError

LABEL_POLICIES = ("observed", "exclude", "static_map")


def check_policy(policy: str) -> str:
    if policy not in LABEL_POLICIES:
        raise ConfigError(f"unknown label policy {policy!r}; use one of {LABEL_POLICIES}")
    return policy
