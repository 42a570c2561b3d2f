"""Offscreen rendering on CPU through MuJoCo's Renderer (EGL by default, OSMesa with MUJOCO_GL=osmesa).

MuJoCo reads ``MUJOCO_GL`` once, at import; the package ``__init__`` sets it first. Software EGL (Mesa
llvmpipe) is on most Linux machines without a
GPU; OSMesa is the fallback. ``LP_NUM_THREADS`` bounds llvmpipe's threads (the benchmark pins it to 1).
"""

from __future__ import annotations

import os

import omnivla.sim.mujoco  # noqa: F401  (sets MUJOCO_GL before mujoco loads)


def import_mujoco():
    """``import mujoco`` with an offscreen GL backend chosen; a clear error if MuJoCo is not installed."""
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - mujoco is a dependency
        raise ImportError("the MuJoCo benchmark needs `mujoco` (pip install -e .)") from exc
    return mujoco


class Cameras:
    """One offscreen renderer per image size for a model; RGB and segmentation of named cameras."""

    def __init__(self, model, hidden_groups: tuple[int, ...] = (3, 4)) -> None:
        self.mujoco = import_mujoco()
        self.model = model
        self._renderers: dict[tuple[int, int], object] = {}
        self.rgb_option = self.mujoco.MjvOption()
        for g in hidden_groups:  # what an RGB camera must never show (hidden objects, sites)
            self.rgb_option.geomgroup[g] = 0
        self.rgb_option.sitegroup[:] = 0
        self.physical_option = self.mujoco.MjvOption()  # every physical geom (thermal sees what is there)
        self.physical_option.geomgroup[4] = 0
        self.physical_option.sitegroup[:] = 0

    def _renderer(self, hw: tuple[int, int]):
        if hw not in self._renderers:
            try:
                self._renderers[hw] = self.mujoco.Renderer(self.model, height=hw[0], width=hw[1])
            except Exception as exc:
                raise RuntimeError(
                    f"MuJoCo offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {exc}. "
                    "Install Mesa's EGL (Debian: libegl1 libgl1-mesa-dri) or OSMesa (libosmesa6) and set "
                    "MUJOCO_GL=egl or MUJOCO_GL=osmesa."
                ) from exc
        return self._renderers[hw]

    def rgb(self, data, camera: str, hw: tuple[int, int]):
        r = self._renderer(hw)
        r.update_scene(data, camera, self.rgb_option)
        return r.render()

    def segmentation(self, data, camera: str, hw: tuple[int, int], physical: bool = False):
        """(H, W) geom id per pixel (-1: background) as the RGB camera (``physical``: all geoms) sees it."""
        r = self._renderer(hw)
        r.enable_segmentation_rendering()
        try:
            r.update_scene(data, camera, self.physical_option if physical else self.rgb_option)
            seg = r.render()
        finally:
            r.disable_segmentation_rendering()
        ids = seg[..., 0].astype(int)
        ids[seg[..., 1] != int(self.mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
