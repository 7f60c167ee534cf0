"""The policy's system turn for BabyAI, in text and in visual mode, for either answer format.

The paper gives prompts for ALFWorld only; like WebShop's, these keep the shape of its
Text-Only Prompt (a role, guidelines as "- " lines, the answer format last) and say what
BALROG's BabyAI instruction prompt says: the six actions with a line each, that the mission is
done by facing the object, and not to repeat an action that changes nothing. The mission itself
is in the first observation ("Your task is to: ..."), as ALFWorld's task is.

Two answer formats: the action alone (``SYSTEM_PROMPT``, ``VISUAL_SYSTEM_PROMPT``: a text
policy), or the JSON object of the paper's Multi-Modal Prompt, whose answer lines
``JSON_ANSWER`` repeats verbatim (``JSON_SYSTEM_PROMPT``, ``VISUAL_JSON_SYSTEM_PROMPT``: the
vlm backend, which reads ``what_you_see`` and ``action`` from the reply; a test checks the lines
against policy.multimodal's copy of the paper's prompt).
"""

from __future__ import annotations

from mctsep.envs.babyai.actions import ACTION_HELP

_ACTIONS = "".join(f"- {name}: {help_}\n" for name, help_ in ACTION_HELP.items())

_REACH = (
    "- You reach an object when it is 1 step forward: facing it from the next cell. \"Go to\" "
    "is done there; pick up, toggle and drop act on that cell. \"Put A next to B\" means "
    "carrying A and dropping it on a cell beside B\n"
    "- You see only the cells in front of you and to your sides, not through walls or closed "
    "doors: turn around and go through doors to find what you cannot see yet\n"
    "- It does not help to repeat an action when the observation does not change\n"
)
ACTION_ANSWER = (
    "- Your response must be exactly one action chosen strictly from provided candidate actions"
)
# The answer lines of the paper's Multi-Modal Prompt, verbatim.
JSON_ANSWER = (
    "- Respond only with a JSON object containing:\n"
    '  - "what_you_see": your detailed observation\n'
    '  - "action": one action name'
)

_ROLE = (
    "You are an agent in BabyAI, a grid world of rooms with walls, doors, keys, balls and "
    "boxes. Your goal is to complete the given mission through a series of actions:\n"
    + _ACTIONS
    + "Follow these guidelines:\n"
)
_TEXT_VIEW = (
    "- Each observation lists what you see: objects with their colour and how many steps "
    "forward and to your left or right they are, and the nearest wall ahead and beside you\n"
)
_IMAGE_VIEW = (
    "- Each observation is an image of what you see: a 7 x 7 grid of cells with you, the "
    "triangle, at the bottom centre pointing up; the cells ahead of you are above you in the "
    "image, your left is its left; cells you cannot see are black\n"
)

SYSTEM_PROMPT = _ROLE + _TEXT_VIEW + _REACH + ACTION_ANSWER
VISUAL_SYSTEM_PROMPT = _ROLE + _IMAGE_VIEW + _REACH + ACTION_ANSWER
JSON_SYSTEM_PROMPT = _ROLE + _TEXT_VIEW + _REACH + JSON_ANSWER
VISUAL_JSON_SYSTEM_PROMPT = _ROLE + _IMAGE_VIEW + _REACH + JSON_ANSWER
