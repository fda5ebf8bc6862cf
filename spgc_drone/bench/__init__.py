"""Benchmarks run by ``spgc bench``: each module defines ``run(quick: bool = False) -> list[dict]``."""
