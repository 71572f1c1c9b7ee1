"""Simulation: the MuJoCo scene with its 19 region sensors, the task (reward, success, resets),
per-episode randomisation, the batched environment and its Gymnasium faces, and the checks and
renders of the hand."""
