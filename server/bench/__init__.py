"""Benchmarks behind ``touchteleop bench ...``: each prints a human table, and with ``--json``
one JSON object on the last line of stdout."""
