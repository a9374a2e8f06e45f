"""Tasks: what a ``graspaff task=NAME`` run does."""
