"""Import first: forces Hugging Face libraries offline before they are imported anywhere.

Nothing in mctsep may download weights or data at run time; a model that is not on disk must be
an error that says so. Both the policy loader and the trainers import this module first, so the
guarantee does not depend on which of them happens to be imported first.
"""

import os

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["TRANSFORMERS_OFFLINE"] = "1"
