"""The fair benchmark: every controller configured by for_robot, tuned by one procedure,
judged on held-out, physically recoverable faults (cases, families, evaluate, tune, report)."""
