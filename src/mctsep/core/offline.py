"""Import first: forces Hugging Face libraries offline, and Ray's usage stats off.

Nothing in mctsep may download weights or data at run time; a model that is not on disk must be
an error that says so. ``huggingface_hub`` reads ``HF_HUB_OFFLINE`` once, when it is imported,
so the flag must be set before that: ``mctsep/__init__`` imports this module before anything
else. When a program imported the hub before mctsep, its constants are switched here too.
Ray reports usage statistics to a server unless told not to; no run of mctsep should.
"""

import os
import sys

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["TRANSFORMERS_OFFLINE"] = "1"
os.environ["HF_DATASETS_OFFLINE"] = "1"
os.environ["RAY_USAGE_STATS_ENABLED"] = "0"

if "huggingface_hub" in sys.modules:  # imported before mctsep: its flag is already read
    import huggingface_hub.constants

    huggingface_hub.constants.HF_HUB_OFFLINE = True
