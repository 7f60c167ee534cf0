"""MCTS over an Env with a Policy, and the extraction of B and P from finished trees."""
