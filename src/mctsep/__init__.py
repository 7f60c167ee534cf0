"""mctsep: train LLM agents with Monte Carlo Tree Search and online preference optimisation.

The layers follow ../DESIGN.md: ``envs`` (environments behind one protocol), ``policy`` (the
model), ``search`` (MCTS and the extraction of B and P), ``train`` (TRL + PEFT), ``loop``.
"""

__version__ = "0.1.0"
