"""Datasets: the synthetic tabletop writer, the fast frame reader and the LightningDataModule."""

import logging


class _NoTorchcodecNoise(logging.Filter):
    """lerobot logs a long traceback when torchcodec finds no FFmpeg; it then falls back to PyAV, and the
    synthetic data stores PNG images, not videos. Keep one line instead of forty."""

    def filter(self, record: logging.LogRecord) -> bool:
        if "libtorchcodec" in record.getMessage():
            record.msg, record.args = (
                "torchcodec unavailable (no FFmpeg libraries); video decoding uses PyAV",
                (),
            )
        return True


logging.getLogger("lerobot.utils.import_utils").addFilter(_NoTorchcodecNoise())
