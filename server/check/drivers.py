"""What a force-control check can drive the arm with (light: the CLI's choices import it)."""

DRIVERS = ("adaptive", "fixed", "impedance")  # the controller, it with fixed gains, the depth baseline
LOCKS = ("wrench", "true-normal", "true-reference")  # the surface lock: its own, or one reading the truth
