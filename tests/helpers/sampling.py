"""Counters on the flow-matching sampler of every policy a test loads, to check how its chunks are drawn."""

from __future__ import annotations


def count_sampling(monkeypatch) -> tuple[list[int], list[int]]:
    """From now on each ``OmniVLAPolicy.from_pretrained`` counts its chunks (``sample_actions`` calls) and
    its action-expert passes (``denoise_step`` calls) into the two lists returned."""
    from omnivla.inference import OmniVLAPolicy

    chunks: list[int] = []
    passes: list[int] = []
    real_load = OmniVLAPolicy.from_pretrained

    def counted(*args, **kwargs):
        policy = real_load(*args, **kwargs)
        model = policy.policy.model
        sample, denoise = model.sample_actions, model.denoise_step
        model.sample_actions = lambda *a, **k: chunks.append(1) or sample(*a, **k)
        model.denoise_step = lambda *a, **k: passes.append(1) or denoise(*a, **k)
        return policy

    monkeypatch.setattr(OmniVLAPolicy, "from_pretrained", counted)
    return chunks, passes
