"""safpick: virtual field trials for robotic safflower picking (simulation side)."""

__version__ = "0.1.0"
