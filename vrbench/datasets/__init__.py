"""Datasets: procedural test volumes, the paper's real volumes and user files."""
