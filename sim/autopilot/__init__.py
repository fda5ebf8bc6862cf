"""The PX4-like MAVLink autopilot emulation around the quadrotor physics (see README.md beside this file)."""
