"""The attention model trained POMO-style on rl4co: model, training, inference.

This package's ``__init__`` imports neither torch nor rl4co (seconds to load).
"""
