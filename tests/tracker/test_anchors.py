"""Anchors from D and loc decoding against values computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker.anchors import anchors_from_shape, decode_boxes


def _shape_with(cell: tuple[int, int], values: tuple[float, float, float, float]) -> np.ndarray:
    d = np.full((4, 21, 21), 0.1)
    d[:, cell[0], cell[1]] = values
    return d


def test_anchor_at_an_off_centre_cell() -> None:
    d = _shape_with((3, 17), (0.1, 0.3, 0.2, 0.05))
    anchors = anchors_from_shape(d)
    assert anchors.shape == (441, 4)
    # l=14.3, r=42.9, t=28.6, b=7.15; cell centre (8*17-80, 8*3-80) = (56, -56).
    np.testing.assert_allclose(anchors[3 * 21 + 17], (70.3, -66.725, 57.2, 35.75), atol=1e-9)
    absolute = anchors_from_shape(d, relative=False)
    # Absolute patch pixels: cell centre 8*j + 63 = 199, 8*i + 63 = 87.
    np.testing.assert_allclose(absolute[80], (213.3, 76.275, 57.2, 35.75), atol=1e-9)


def test_centre_and_corner_cells() -> None:
    anchors = anchors_from_shape(np.full((4, 21, 21), 0.25))
    np.testing.assert_allclose(anchors[10 * 21 + 10], (0.0, 0.0, 71.5, 71.5), atol=1e-9)
    np.testing.assert_allclose(anchors[0], (-80.0, -80.0, 71.5, 71.5), atol=1e-9)
    np.testing.assert_allclose(anchors[20], (80.0, -80.0, 71.5, 71.5), atol=1e-9)
    np.testing.assert_allclose(anchors[440], (80.0, 80.0, 71.5, 71.5), atol=1e-9)


def test_batched_shape_gives_batched_anchors() -> None:
    d = np.stack([_shape_with((3, 17), (0.1, 0.3, 0.2, 0.05)), np.full((4, 21, 21), 0.25)])
    anchors = anchors_from_shape(d)
    assert anchors.shape == (2, 441, 4)
    np.testing.assert_allclose(anchors[1, 220], (0.0, 0.0, 71.5, 71.5), atol=1e-9)


def test_loc_decoding_at_a_cell() -> None:
    anchors = anchors_from_shape(_shape_with((3, 17), (0.1, 0.3, 0.2, 0.05)))
    loc = np.zeros((4, 21, 21))
    loc[:, 3, 17] = (0.5, -0.2, math.log(2.0), 0.0)
    boxes = decode_boxes(loc, anchors)
    np.testing.assert_allclose(boxes[80], (98.9, -73.875, 114.4, 35.75), atol=1e-9)
    # Zero regression leaves other anchors unchanged.
    np.testing.assert_allclose(boxes[0], anchors[0], atol=1e-12)


def test_bad_shape_is_refused() -> None:
    with pytest.raises(ValueError, match="D must be"):
        anchors_from_shape(np.zeros((3, 21, 21)))
