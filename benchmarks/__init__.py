"""terrasim's benchmarks: ``python -m benchmarks [SUITE ...]`` prints a table (and writes CSV/JSON with --out).

Speed is measured here, never in tests. Each suite returns rows of one table; ratios are measured side by side in
one run, and absolute times are only quoted from the machine that printed them.
"""
