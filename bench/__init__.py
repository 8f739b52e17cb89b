"""The benchmarks of `gaitspec bench` (and `python -m bench` from a checkout): speed, size,
memory and accuracy, each module's `figures(quick)` a list of `figures.Figure`."""
