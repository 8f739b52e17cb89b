"""python-can nodes: the virtual exoskeleton (playback), the lab host runtime, and the replay
of a recorded bus log through the Python model."""
