"""Learning: rl_games' recurrent PPO configured for the task, the training worker (epochs,
checkpoints, exact resume, signals), evaluation episodes, metrics and the run's score."""
