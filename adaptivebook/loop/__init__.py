"""The one loop class of every loop kind, with its parts as attributes."""
