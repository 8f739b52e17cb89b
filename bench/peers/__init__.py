"""The default spec's gait logic written for other Python state-machine libraries, so that
`gaitspec bench` times them against the generated reference model on the same trace."""
