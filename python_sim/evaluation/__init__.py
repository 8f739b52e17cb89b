"""Evaluation against reference contact: event matching, accuracy tables, gait statistics, run summaries."""
