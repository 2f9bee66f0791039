"""Benchmarks behind ``qcbr bench``: each module exposes ``register(bench_subparsers)``.

They print JSON with ``--json`` and report ratios measured in the same run, never absolute
targets checked in a test.
"""
