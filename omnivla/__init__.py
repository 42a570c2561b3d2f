"""OmniVLA: vision-language-action policies with thermal, mmWave and acoustic senses (see README.md)."""

from omnivla.config_utils import register_resolvers

register_resolvers()
