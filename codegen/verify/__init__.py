"""Formal verification of gaitspec specs."""
