"""Environments behind one protocol (``envs.base``). Nothing here imports the rest of mctsep."""
