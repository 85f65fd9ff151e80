"""Matplotlib figures (headless, Agg), drawn from results tables; nothing here runs a simulation."""
