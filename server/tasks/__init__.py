"""Swabbing tasks: geometry as data, autonomous playback, joystick input, live scoring, trials."""
