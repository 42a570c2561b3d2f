"""Tiny, randomly initialised model assets written to a local folder, so everything runs offline.

lerobot's SmolVLA reads its VLM architecture with ``AutoConfig``/``AutoProcessor.from_pretrained`` and its
tokenizer with ``AutoTokenizer``; pointing those at a folder made here gives the real code paths without a
model hub. The assets are deterministic: the same arguments always produce the same files.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers

from omnivla.files import write_once

# A small corpus covering the instructions of the synthetic tasks and everyday manipulation words; the
# byte-level BPE still encodes any other text (as bytes), so user tasks never fail to tokenize.
_CORPUS = [
    "pick up the cold can and put it in the bowl",
    "open the box that has something inside",
    "pull the cloth off the ringing phone",
    "pick the warm drink and place it in the container",
    "move the red block to the left of the blue cup",
    "grasp the object, lift it, and put it down on the table",
    "find the hidden item under the towel and uncover it",
    "push the button, close the drawer, stack the cubes",
    "0 1 2 3 4 5 6 7 8 9 . , ? ! : ; - ( ) \n",
]

SMOLVLM_SPECIAL_TOKENS = {
    "fake_image_token": "<fake_token_around_image>",
    "image_token": "<image>",
    "global_image_token": "<global-img>",
    "end_of_utterance_token": "<end_of_utterance>",
    "video_token": "<video>",
}
PAD, BOS, EOS, UNK = "<pad>", "<bos>", "<eos>", "<unk>"


@dataclass(frozen=True)
class TinyVLMSpec:
    """Sizes of a tiny SmolVLM (also used for the tiny PaliGemma of Pi0)."""

    image_size: int = 64
    patch_size: int = 16
    vision_hidden: int = 32
    vision_layers: int = 1
    vision_heads: int = 2
    text_hidden: int = 64
    text_layers: int = 2
    text_heads: int = 4
    text_kv_heads: int = 2
    scale_factor: int = 2
    vocab_size: int = 400

    @property
    def head_dim(self) -> int:
        return self.text_hidden // self.text_heads


def build_tokenizer(vocab_size: int, extra_special: dict[str, str] | None = None):
    """A byte-level BPE tokenizer trained on a fixed small corpus (deterministic, milliseconds)."""
    from transformers import PreTrainedTokenizerFast

    extra_special = extra_special or {}
    specials = [PAD, BOS, EOS, UNK, *extra_special.values()]
    tok = Tokenizer(models.BPE(unk_token=UNK))
    tok.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    tok.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=specials,
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tok.train_from_iterator(_CORPUS * 4, trainer=trainer)
    return PreTrainedTokenizerFast(
        tokenizer_object=tok,
        pad_token=PAD,
        bos_token=BOS,
        eos_token=EOS,
        unk_token=UNK,
        extra_special_tokens=extra_special,
    )


def write_tiny_smolvlm(folder: str | Path, spec: TinyVLMSpec = TinyVLMSpec()) -> Path:
    """Write config.json + tokenizer + processor of a tiny SmolVLM to ``folder``; returns the folder."""
    from transformers import SmolVLMConfig, SmolVLMImageProcessor, SmolVLMProcessor, SmolVLMVideoProcessor

    def write(out: Path) -> None:
        tokenizer = build_tokenizer(spec.vocab_size, SMOLVLM_SPECIAL_TOKENS)
        vocab = len(tokenizer)
        config = SmolVLMConfig(
            vision_config={
                "hidden_size": spec.vision_hidden,
                "intermediate_size": 2 * spec.vision_hidden,
                "num_hidden_layers": spec.vision_layers,
                "num_attention_heads": spec.vision_heads,
                "image_size": spec.image_size,
                "patch_size": spec.patch_size,
            },
            text_config={
                "model_type": "llama",
                "hidden_size": spec.text_hidden,
                "intermediate_size": 2 * spec.text_hidden,
                "num_hidden_layers": spec.text_layers,
                "num_attention_heads": spec.text_heads,
                "num_key_value_heads": spec.text_kv_heads,
                "head_dim": spec.head_dim,
                "vocab_size": vocab,
                "max_position_embeddings": 1024,
                "pad_token_id": tokenizer.pad_token_id,
            },
            scale_factor=spec.scale_factor,
            image_token_id=tokenizer.convert_tokens_to_ids(SMOLVLM_SPECIAL_TOKENS["image_token"]),
            vocab_size=vocab,
        )
        config.save_pretrained(out)
        image_seq_len = (spec.image_size // spec.patch_size) ** 2 // spec.scale_factor**2
        size = {"longest_edge": spec.image_size}
        processor = SmolVLMProcessor(
            image_processor=SmolVLMImageProcessor(size=size, max_image_size=size, do_image_splitting=False),
            tokenizer=tokenizer,
            video_processor=SmolVLMVideoProcessor(size=size, max_image_size=size),
            image_seq_len=image_seq_len,
        )
        processor.save_pretrained(out)

    return write_once(Path(folder), {"kind": "smolvlm", **asdict(spec)}, write)


def write_tiny_tokenizer(folder: str | Path, vocab_size: int = 400) -> Path:
    """Write a tiny tokenizer alone (Pi0's PaliGemma tokenizer stand-in)."""

    def write(out: Path) -> None:
        build_tokenizer(vocab_size).save_pretrained(out)

    return write_once(Path(folder), {"kind": "tokenizer", "vocab_size": vocab_size}, write)
