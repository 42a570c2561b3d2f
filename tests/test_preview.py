import numpy as np
import pytest

from omnivla.preview import contact_sheet


def test_contact_sheet_places_each_tile_in_its_cell():
    red = np.zeros((8, 10, 3), np.uint8)
    red[..., 0] = 255
    blue = np.zeros((8, 10, 3), np.uint8)
    blue[..., 2] = 255
    sheet = contact_sheet([[red, blue], [blue, red]], ["a", "b"], scale=2)
    tile_h, tile_w, gap, title = 16, 20, 4, 18
    assert (sheet[title : title + tile_h, :tile_w] == [255, 0, 0]).all()
    assert (sheet[title : title + tile_h, tile_w + gap : 2 * tile_w + gap] == [0, 0, 255]).all()
    assert (sheet[title + tile_h + gap : title + 2 * tile_h + gap, :tile_w] == [0, 0, 255]).all()


def test_contact_sheet_rejects_ragged_input():
    tile = np.zeros((8, 8, 3), np.uint8)
    with pytest.raises(ValueError, match="one per title"):
        contact_sheet([[tile]], ["a", "b"])
    with pytest.raises(ValueError, match=r"tile \(0, 1\)"):
        contact_sheet([[tile, np.zeros((4, 4, 3), np.uint8)]], ["a", "b"])
