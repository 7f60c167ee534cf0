"""The model: action priors, greedy action, critic. Knows prompts and models, never trees."""
