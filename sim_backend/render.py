"""The overhead camera's image, rendered as a grid of tiles, whole or only where colour is.

Why tiles: TinyRenderer's cost is per output pixel (its buffers are cleared, copied and
converted for every pixel, whatever the scene holds; an empty table costs what the arm
does), so a frame is cheap only if few pixels are rendered. A window rendered through an
off-centre projection is not bit-identical to the same pixels of a one-piece render
(float32 barycentrics: measured, one pixel one level off in one 60x60 window of eight, an
edge pixel flipped in one of 200), so the whole image is itself made of the tiles: a frame
of only some tiles then holds exactly the whole frame's pixels in them.

Every pixel the scene does not colour is grey (R = G = B): the table, the backplane and
the links are grey and the light is white. `around` renders only the tiles under the
coloured balls and leaves the others as the background (the scene without arm or object),
which differs from the whole frame only in grey pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import pybullet

from sim_backend import scene_colours
from sim_backend.view import CameraView

# 80 x 60 px: a ball's window touches about two tiles, and a whole 640 x 480 frame of 64
# tiles costs what one piece did (smaller tiles: more calls, each with a fixed cost).
TILE_PX = (80, 60)
Box = tuple[int, int, int, int]  # pixel columns x0..x1 and rows y0..y1, inclusive
Window = tuple[int, int, int, int]  # pixel columns x0..x1 and rows y0..y1, ends excluded (segmentation's)


@dataclass(frozen=True)
class Tile:
    x: int
    y: int
    width: int
    height: int
    projection: tuple[float, ...]

    def touches(self, box: Box) -> bool:
        x0, y0, x1, y1 = box
        return x0 < self.x + self.width and self.x <= x1 and y0 < self.y + self.height and self.y <= y1


Pieces = tuple[tuple[Tile, np.ndarray], ...]  # rendered tiles and their pixels (`TiledRenderer.rendered_around`)


def tile_grid(view: CameraView, tile_px: tuple[int, int] = TILE_PX) -> tuple[Tile, ...]:
    """The image cut into tiles of `tile_px` (the last column and row narrower where it does not divide)."""
    tw, th = min(tile_px[0], view.width), min(tile_px[1], view.height)
    return tuple(Tile(x, y, min(tw, view.width - x), min(th, view.height - y),
                      view.window_projection(x, y, min(tw, view.width - x), min(th, view.height - y)))
                 for y in range(0, view.height, th) for x in range(0, view.width, tw))


class TiledRenderer:
    """Renders one PyBullet client's scene through `view`, tile by tile, as BGR uint8."""

    def __init__(self, client: int, view: CameraView, tile_px: tuple[int, int] = TILE_PX) -> None:
        self.client = client
        self.view = view
        self.tiles = tile_grid(view, tile_px)
        # Each tile's columns and rows as arrays: which tiles a box touches is one test over all.
        self._spans = np.array([(t.x, t.y, t.x + t.width, t.y + t.height) for t in self.tiles]).T
        self.background: np.ndarray | None = None

    def keep_background(self) -> None:
        """What the scene shows now (built without arm or object) is the background of `around`."""
        self.background = self.whole()
        self.background.setflags(write=False)

    def whole(self) -> np.ndarray:
        return self._render(self.tiles, np.empty((self.view.height, self.view.width, 3), np.uint8))

    def around(self, boxes: Sequence[Box]) -> np.ndarray:
        """The tiles that touch any box rendered, the background elsewhere."""
        return self.rendered_around(boxes)[0]

    def rendered_around(self, boxes: Sequence[Box]) -> tuple[np.ndarray, Pieces]:
        """`around(boxes)`, with the tiles it rendered and their pixels (copies): `compose`
        makes the same image of them again, without rendering and without keeping a frame.
        Raises RuntimeError before `keep_background`."""
        background = self._background("around()")
        wanted = np.zeros(len(self.tiles), bool)
        for box in boxes:
            wanted |= self._touching(box)
        tiles = [self.tiles[i] for i in np.flatnonzero(wanted)]
        image = self._render(tiles, background.copy())
        return image, tuple((tile, image[tile.y:tile.y + tile.height, tile.x:tile.x + tile.width].copy())
                            for tile in tiles)

    def compose(self, pieces: Pieces) -> np.ndarray:
        """The image `rendered_around` gave with these pieces: the background, the pieces' pixels
        on it. Raises RuntimeError before `keep_background`."""
        image = self._background("compose()").copy()
        for tile, pixels in pieces:
            image[tile.y:tile.y + tile.height, tile.x:tile.x + tile.width] = pixels
        return image

    def _background(self, caller: str) -> np.ndarray:
        if self.background is None:
            raise RuntimeError(f"no background kept yet: keep_background() before {caller}")
        return self.background

    def windows(self, boxes: Sequence[Box]) -> tuple[Window, ...]:
        """For each box, the span of the tiles that touch it: where `around(boxes)` rendered it."""
        spans = []
        for box in boxes:
            touched = self._spans[:, self._touching(box)]
            if touched.size:
                spans.append((int(touched[0].min()), int(touched[1].min()), int(touched[2].max()),
                              int(touched[3].max())))
        return tuple(spans)

    def _touching(self, box: Box) -> np.ndarray:
        """Which tiles `box` touches (`Tile.touches`, for every tile at once)."""
        x0, y0, x1, y1 = box
        left, top, right, bottom = self._spans
        return (x0 < right) & (left <= x1) & (y0 < bottom) & (top <= y1)

    def _render(self, tiles: Sequence[Tile], image: np.ndarray) -> np.ndarray:
        for tile in tiles:
            _, _, rgba, _, _ = pybullet.getCameraImage(
                tile.width,
                tile.height,
                viewMatrix=self.view.view_matrix,
                projectionMatrix=tile.projection,
                renderer=pybullet.ER_TINY_RENDERER,
                shadow=0,
                lightDirection=scene_colours.LIGHT_DIRECTION,
                lightColor=(1.0, 1.0, 1.0),
                lightAmbientCoeff=scene_colours.LIGHT_AMBIENT,
                lightDiffuseCoeff=scene_colours.LIGHT_DIFFUSE,
                lightSpecularCoeff=scene_colours.LIGHT_SPECULAR,
                flags=pybullet.ER_NO_SEGMENTATION_MASK,
                physicsClientId=self.client,
            )
            rgba = np.asarray(rgba, dtype=np.uint8).reshape(tile.height, tile.width, 4)
            # Straight into the frame: a numpy channel reversal cost 1.35 ms a frame, this ~0.05.
            cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGR, dst=image[tile.y:tile.y + tile.height, tile.x:tile.x + tile.width])
        return image
