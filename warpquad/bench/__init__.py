"""Benchmarks behind `warpquad bench`: throughput against MuJoCo, work counts."""
