"""The transition-smoothing variant study: metrics (study), and above them the report and plots."""
