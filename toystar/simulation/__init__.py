"""A run from its scene file to its outputs: the scene, the initial particles, the time
step and the watchdog, the time loop, the output folder and --resume."""
