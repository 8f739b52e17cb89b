"""Simulation, traces, metrics and reports over gaitspec models."""
