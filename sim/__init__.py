"""The bundled simulator: quadrotor and arm physics, and a PX4-like MAVLink autopilot."""
