"""Subcommands of ``spgc``: each module defines ``register(subparsers)``; cli.py discovers them."""
