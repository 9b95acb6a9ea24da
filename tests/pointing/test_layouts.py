"""The Foxglove layouts the package ships (`pointing layout`) name only topics a recording has,
and the same panels."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from pointing.record import topics

DOCS = Path(__file__).resolve().parents[2] / "pointing" / "assets"
RECORDED = {*topics.SCHEMAS, topics.IMAGE, topics.ANNOTATIONS}


def topics_named(layout: dict) -> set[str]:
    text = json.dumps(layout["configById"])
    return {t for t in re.findall(r'"(/[a-z]+(?:/[a-z]+)?)', text)}


@pytest.mark.parametrize(("name", "image_panel"), [("foxglove-layout.json", "Image"),
                                                   ("foxglove-layout-studio-1.48.json", "ImageViewPanel")])
def test_a_layout_names_only_recorded_topics(name: str, image_panel: str) -> None:
    layout = json.loads((DOCS / name).read_text())
    named = topics_named(layout)
    assert named <= RECORDED, named - RECORDED
    assert {topics.IMAGE, topics.ANNOTATIONS, topics.JOINTS, topics.LEARNER} <= named
    panels = {key.split("!")[0] for key in layout["configById"]}
    assert image_panel in panels and panels - {image_panel} == {"Plot", "StateTransitions", "RawMessages"}


def test_both_layouts_hold_the_same_panels_in_the_same_places() -> None:
    new, old = (json.loads((DOCS / n).read_text()) for n in ("foxglove-layout.json",
                                                              "foxglove-layout-studio-1.48.json"))
    rename = json.dumps(new["layout"]).replace('"Image!camera"', '"ImageViewPanel!camera"')
    assert json.loads(rename) == old["layout"]
    assert {k: v for k, v in new["configById"].items() if not k.startswith("Image!")} == \
           {k: v for k, v in old["configById"].items() if not k.startswith("ImageViewPanel!")}
