"""The learning robot: the episode loop and the paper's experiments."""
