"""Parameter sweeps: many scenarios in batched launches, resumable results, local or Ray execution."""
