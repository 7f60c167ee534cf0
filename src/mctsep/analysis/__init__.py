"""Audits of what the search produced (B and P), against an environment's Oracle if it has one."""
