"""Closed-loop evaluation with the paper's metrics (success rate, task score, stage 1 and stage 2)."""
