"""Tiny random Grounding DINO and SAM 2 folders, written offline: the whole ``grounded_sam2`` path runs in
tests and benchmarks on CPU in milliseconds per frame, with no download. The masks are meaningless."""

from __future__ import annotations

import string
from pathlib import Path

from omnivla.files import write_once

#: words the tiny tokenizer knows as whole tokens (anything else falls back to letters)
VOCAB_WORDS = ["drink", "can", "cardboard", "box", "cloth", "object", "cup", "hot", "metal"]


def write_tiny_grounding_dino(folder: str | Path, image_size: int = 128, seed: int = 0) -> Path:
    import torch
    from transformers import (
        BertConfig,
        BertTokenizerFast,
        GroundingDinoConfig,
        GroundingDinoForObjectDetection,
        GroundingDinoImageProcessor,
        GroundingDinoProcessor,
    )

    def write(out: Path) -> None:
        torch.manual_seed(seed)
        vocab = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]", ".", *VOCAB_WORDS, *string.ascii_lowercase]
        tokenizer = BertTokenizerFast(vocab={w: i for i, w in enumerate(vocab)})
        text = BertConfig(
            vocab_size=len(vocab),
            hidden_size=32,
            num_hidden_layers=1,
            num_attention_heads=2,
            intermediate_size=64,
            max_position_embeddings=64,
        )
        config = GroundingDinoConfig(
            text_config=text,
            d_model=32,
            encoder_layers=1,
            decoder_layers=2,  # Grounding DINO needs >= 2 decoder layers
            encoder_ffn_dim=64,
            decoder_ffn_dim=64,
            encoder_attention_heads=2,
            decoder_attention_heads=2,
            num_queries=20,
            max_text_len=32,
            num_feature_levels=2,
            backbone_config={
                "model_type": "resnet",
                "embedding_size": 8,
                "hidden_sizes": [8, 16, 32, 64],
                "depths": [1, 1, 1, 1],
                "out_features": ["stage3", "stage4"],
            },
            use_timm_backbone=False,
            use_pretrained_backbone=False,
        )
        model = GroundingDinoForObjectDetection(config).eval()
        size = {"shortest_edge": image_size, "longest_edge": image_size}
        processor = GroundingDinoProcessor(
            image_processor=GroundingDinoImageProcessor(size=size), tokenizer=tokenizer
        )
        model.save_pretrained(out)
        processor.save_pretrained(out)

    marker = {"kind": "tiny_grounding_dino", "image_size": image_size, "seed": seed}
    return write_once(Path(folder), marker, write)


def write_tiny_sam2(folder: str | Path, image_size: int = 128, seed: int = 0) -> Path:
    import torch
    from transformers import (
        Sam2Config,
        Sam2HieraDetConfig,
        Sam2ImageProcessor,
        Sam2Model,
        Sam2Processor,
        Sam2VisionConfig,
    )

    def write(out: Path) -> None:
        torch.manual_seed(seed)
        s = image_size // 4
        hiera = Sam2HieraDetConfig(
            hidden_size=16,
            num_attention_heads=1,
            blocks_per_stage=[1, 1, 2, 1],  # a global-attention block may not open a query-pooled stage
            embed_dim_per_stage=[16, 32, 64, 128],
            num_attention_heads_per_stage=[1, 1, 1, 1],
            window_size_per_stage=[4, 4, 4, 4],
            global_attention_blocks=[3],
            window_positional_embedding_background_size=[4, 4],
            image_size=[image_size, image_size],
        )
        vision = Sam2VisionConfig(
            backbone_config=hiera,
            backbone_channel_list=[128, 64, 32, 16],
            backbone_feature_sizes=[[s, s], [s // 2, s // 2], [s // 4, s // 4]],
            fpn_hidden_size=32,
        )
        config = Sam2Config(
            vision_config=vision,
            prompt_encoder_config={"hidden_size": 32, "image_size": image_size, "patch_size": 16},
            mask_decoder_config={
                "hidden_size": 32,
                "mlp_dim": 64,
                "num_attention_heads": 2,
                "iou_head_hidden_dim": 32,
            },
        )
        model = Sam2Model(config).eval()
        processor = Sam2Processor(
            image_processor=Sam2ImageProcessor(size={"height": image_size, "width": image_size})
        )
        model.save_pretrained(out)
        processor.save_pretrained(out)

    marker = {"kind": "tiny_sam2", "image_size": image_size, "seed": seed}
    return write_once(Path(folder), marker, write)


def write_tiny_grounded_sam2(folder: str | Path) -> tuple[Path, Path]:
    """(detector folder, SAM 2 folder) under ``folder``, for ``segmenter.detector=... segmenter.sam=...``."""
    folder = Path(folder)
    return write_tiny_grounding_dino(folder / "grounding_dino"), write_tiny_sam2(folder / "sam2")
