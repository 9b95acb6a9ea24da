"""Builds the vision's plain parameters from the validated config (the only place they meet)."""

from __future__ import annotations

from pointing.perception.vision import ColourRange, VisionParams
from pointing.setup.config import ColourConfig, Config


def colour_range(colour: ColourConfig) -> ColourRange:
    return ColourRange(colour.hue_deg, colour.saturation_min, colour.value_min)


def vision_params(config: Config) -> VisionParams:
    v = config.vision
    return VisionParams(
        hand=colour_range(v.hand),
        object=colour_range(v.object),
        min_area_px=v.min_area_px,
        kernel_px=v.kernel_px,
        cover_threshold_px=v.cover_threshold_px,
    )
