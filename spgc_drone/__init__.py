"""spgc-drone: safe planning and model-free performance-guaranteed control (SP-PGC) over MAVLink."""

__version__ = "0.1.0"
