"""The frame a visual environment shows with its first observation.

``Env.reset`` returns text, as every environment's first observation is; a visual one shows a
frame with it too, which the later steps carry in ``Step.image``. Such an environment offers
``observation() -> Observation`` (text and frame: ``envs.babyai``); search and evaluation ask
it once after each reset, so that s_0 carries its frame like every later state.
"""

from __future__ import annotations

from typing import Any

from mctsep.core.types import Observation
from mctsep.envs.base import Env


def first_frame(env: Env) -> Any:
    """The current observation's frame where ``env`` shows frames, else None.

    Only an ``Observation`` counts: WebShop's ``observation()`` returns its page as text.
    """
    observe = getattr(env, "observation", None)
    seen = observe() if callable(observe) else None
    return seen.image if isinstance(seen, Observation) else None
