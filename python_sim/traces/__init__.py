"""Traces: the in-memory trace, trace files with their bindings, runners, result files."""
