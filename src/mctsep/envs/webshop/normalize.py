"""WebShop's colour normalisation (a port of ``web_agent_site/engine/normalize.py``).

The option reward compares a purchased option value with the goal's option values only after
passing both through ``normalize_color``, so the mapping has to be WebShop's exactly, quirks
included:

* ``COLOR_SET`` is WebShop's list, in WebShop's order, and the *first* entry of that list that
  occurs anywhere in the string wins (``"light blue"`` -> ``"blue"``, because ``"blue"`` comes
  before ``"light"``; ``"heather charcoal"`` -> ``"charcoal"``).
* It is a plain substring test: ``"titanium"`` contains ``"tan"`` and ``"standard"`` contains
  ``"tan"``, so both map to ``"tan"``; size values go through it too.
* It is case-sensitive and WebShop calls it *before* lower-casing, so ``"Black"`` stays
  ``"Black"``. WebShop's loader lower-cases every option value, so in practice the values are
  lower case already.
* A string with no colour in it comes back unchanged.

Only ``normalize_color`` is ported: the module's size tables (``SIZE_SET``, ``SIZE_PATTERNS``)
and ``normalize_color_size`` feed nothing in the environment or the reward.
"""

from __future__ import annotations

# WebShop's COLOR_SET, same entries, same order (the order decides which colour is found first).
COLOR_SET: tuple[str, ...] = (
    "alabaster", "apricot", "aqua", "ash", "asphalt", "azure", "banana", "beige", "black",
    "blue", "blush", "bordeaux", "bronze", "brown", "burgundy", "camel", "camo", "caramel",
    "champagne", "charcoal", "cheetah", "chestnut", "chocolate", "christmas", "coffee",
    "cognac", "copper", "coral", "cranberry", "cream", "crystal", "dark", "denim", "eggplant",
    "elephant", "espresso", "fuchsia", "gold", "granite", "grape", "graphite", "grass", "gray",
    "green", "grey", "heather", "indigo", "ivory", "ivy", "khaki", "lavender", "lemon",
    "leopard", "light", "lilac", "lime", "magenta", "maroon", "mauve", "merlot", "midnight",
    "mint", "mocha", "multicolor", "mushroom", "mustard", "natural", "navy", "nude", "olive",
    "orange", "peach", "pewter", "pink", "plum", "purple", "rainbow", "red", "rose", "royal",
    "rust", "sand", "sapphire", "seashell", "silver", "skull", "slate", "steel", "stone",
    "stonewash", "sunflower", "tan", "taupe", "teal", "tiger", "turquoise", "violet", "walnut",
    "wheat", "white", "wine", "yellow",
)  # fmt: skip


def normalize_color(color_string: str) -> str:
    """The first ``COLOR_SET`` entry that is a substring of ``color_string``, else the string."""
    return next((color for color in COLOR_SET if color in color_string), color_string)
