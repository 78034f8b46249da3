"""Shared basics every layer may use: parameter specs, input checks, configuration errors,
resource lookup, run identity, step timing, the HIL contract version and the standards'
running-behaviour metrics. Pure Python and NumPy; imports no other project package."""
