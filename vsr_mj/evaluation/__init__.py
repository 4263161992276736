"""Evaluating controllers: the compiled rollout, the batched evaluator, `build` (a config to its robot, controller and evaluator)."""
