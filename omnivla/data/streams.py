"""A dataset must carry every stream the run reads, in the shape and dtype the configured sensors read:
checked once at start, naming the key, the dataset and both shapes."""

from __future__ import annotations

from omnivla.perception.pipeline import SensorPipeline


class MissingStreamError(KeyError):
    """The dataset lacks a stream the configured sensors or cameras need."""

    def __str__(self) -> str:
        return str(self.args[0])


class StreamShapeError(ValueError):
    """A dataset stream whose shape or dtype is not what the configured sensor reads."""


def check_streams(features: dict, pipeline: SensorPipeline, repo_id: str) -> None:
    needed = {pipeline.rgb_key: "RGB camera", "observation.state": "state", "action": "action"}
    needed |= {key: f"sensor '{name}'" for name, key in pipeline.raw_keys.items()}
    if pipeline.mode == "masked":  # the streams the segmenter says it reads (the oracle's label maps)
        segmenter = f"{pipeline.segmenter.registry_name} segmenter"
        needed |= dict.fromkeys(pipeline.segmenter.observation_keys() or (), segmenter)
    for key, who in needed.items():
        if key not in features:
            raise MissingStreamError(
                f"dataset '{repo_id}' has no stream '{key}' needed by the {who}; "
                f"its streams are: {', '.join(sorted(features))}"
            )
    if pipeline.mode == "rgb":  # the raw streams are not read
        return
    for name, key in pipeline.raw_keys.items():
        want = pipeline.sensors[name].raw_spec()
        shape, dtype = tuple(features[key].get("shape") or ()), features[key].get("dtype")
        if shape != tuple(want.shape) or dtype != want.dtype:
            raise StreamShapeError(
                f"dataset '{repo_id}' stream '{key}' is {dtype} {shape}, but sensor '{name}' as configured "
                f"reads {want.dtype} {tuple(want.shape)} (its raw_spec()): the data was recorded with "
                f"another rig; configure the sensor that recorded it, or generate the data with this one"
            )
