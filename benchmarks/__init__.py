"""Throughput benchmarks (issue 5): `python -m benchmarks.gpu`."""
