"""Learning in the loop (thesis section 6.2): collect with the current controller, retrain, evaluate, repeat."""

from mobipush.learning.loop import LearnConfig, RoundResult, finished_rounds, learn

__all__ = ["LearnConfig", "RoundResult", "finished_rounds", "learn"]
