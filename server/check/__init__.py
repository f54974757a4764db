"""Headless checks: controller + simulator episodes scored against the simulator's ground truth."""
