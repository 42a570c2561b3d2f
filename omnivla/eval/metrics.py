"""Per-trial results and the paper's summary metrics.

Task score (paper, section IV): 0.5 for reaching and grasping the right object (stage 1) plus 0.5 for
completing the manipulation (stage 2). Success rate is the fraction of trials that complete stage 2.
Manipulation rate (ours, not the paper's): the task's manipulation done on whichever candidate was grasped
first, right or wrong. A policy that cannot tell the candidates apart but has learned the motion (VLA-RGB)
has a manipulation rate near the expert's and a stage-1 rate near chance (1 / number of candidates).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass


@dataclass
class TrialResult:
    task: str
    seed: int
    steps: int
    right_object: bool  # stage 1
    success: bool  # stage 2
    manipulation: bool = False  # the manipulation done on the first candidate grasped, right or wrong
    clipped_actions: int = 0
    nonfinite_actions: int = 0
    failure: str | None = None  # why a trial failed: "timeout after N steps", "non-finite action at step t"

    @property
    def score(self) -> float:
        return 0.5 * self.right_object + 0.5 * self.success

    def to_json(self) -> dict:
        return asdict(self) | {"score": self.score}


#: the paper's per-task metrics in a summary (what reports and training runs' metrics.json carry)
METRIC_KEYS = ("success_rate", "task_score", "stage1_rate", "stage2_rate", "manipulation_rate")


def summarize(trials: Sequence[TrialResult]) -> dict[str, dict[str, float]]:
    """Metrics per task (and ``all``): trials, success rate, task score, stage-1/2 rates, mean steps."""
    groups: dict[str, list[TrialResult]] = {}
    for trial in trials:
        groups.setdefault(trial.task, []).append(trial)
    if len(groups) > 1:
        groups["all"] = list(trials)
    out = {}
    for task, ts in groups.items():
        n = len(ts)
        success = sum(t.success for t in ts) / n  # stage 2 done is the task's success
        out[task] = {
            "trials": n,
            "success_rate": success,
            "task_score": sum(t.score for t in ts) / n,
            "stage1_rate": sum(t.right_object for t in ts) / n,
            "stage2_rate": success,
            "manipulation_rate": sum(t.manipulation for t in ts) / n,
            "mean_steps": sum(t.steps for t in ts) / n,
            "clipped_actions": sum(t.clipped_actions for t in ts),
            "failed_nonfinite": sum(t.nonfinite_actions > 0 for t in ts),
            "timeouts": sum((t.failure or "").startswith("timeout") for t in ts),
        }
    return out


def markdown_table(summary: dict[str, dict[str, float]]) -> str:
    lines = [
        "| task | trials | success rate | task score | stage 1 | stage 2 | manipulation | mean steps |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for task, m in summary.items():
        lines.append(
            f"| {task} | {m['trials']} | {m['success_rate']:.0%} | {m['task_score']:.2f} | "
            f"{m['stage1_rate']:.0%} | {m['stage2_rate']:.0%} | {m['manipulation_rate']:.0%} | "
            f"{m['mean_steps']:.1f} |"
        )
    return "\n".join(lines)
