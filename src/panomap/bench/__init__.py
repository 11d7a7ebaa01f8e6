"""Benchmarks that reproduce the paper's evaluation (``panomap bench paper``)."""
