import numpy as np
import pytest

from hredm.errors import ConfigError, DataFileError
from hredm.execution.house import load_house, load_map
from tests.execution.helpers import two_rooms, write_map, write_places


def test_the_shipped_house_has_a_safe_place_per_activity():
    house = load_house()
    assert house.map.shape == (160, 240) and house.map.resolution == 0.05
    assert house.map.size_m == (12.0, 8.0)
    expected = {
        "home",
        "user_seat",
        "dining_table",
        "bathroom",
        "rehabilitation_area",
        "counselling_corner",
        "living_room",
        "assessment_station",
        "study",
        "kitchen",
        "door",
    }
    assert set(house.places) == expected
    for place in house.places.values():
        assert house.map.clearance_at(place.pose.x, place.pose.y) > 0.25, place.name


def test_cells_and_metres_agree_with_map_server():
    grid = load_house().map
    # row 0 is the top of the image, the largest y
    assert grid.to_cell(0.01, 7.99) == (0, 0)
    assert grid.to_cell(11.99, 0.01) == (159, 239)
    assert grid.to_world(*grid.to_cell(3.33, 2.22)) == pytest.approx((3.325, 2.225))


def test_a_users_own_map_and_places_load(tmp_path):
    map_file = write_map(tmp_path, two_rooms())
    places = write_places(tmp_path / "places.yaml", {"home": (1.0, 2.0), "desk": (5.0, 2.0)})
    house = load_house(map_file, places)
    assert house.map.shape == (40, 60)
    assert house.place("desk").pose.x == 5.0
    with pytest.raises(ConfigError, match="unknown place 'sofa'; expected one of home, desk"):
        house.place("sofa")


def test_negate_flips_the_image(tmp_path):
    grid = two_rooms()
    plain = load_map(write_map(tmp_path / "a", grid))
    flipped = load_map(write_map(tmp_path / "b", ~grid, negate=1))
    assert np.array_equal(plain.occupied, flipped.occupied)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"resolution": None}, "field 'resolution' is missing"),
        ({"resolution": "-1"}, "field 'resolution': expected a number in"),
        ({"origin": "[0, 0]"}, "field 'origin': expected \\[x, y, yaw\\]"),
        ({"origin": "[0, 0, 0.5]"}, "a rotated map"),
        ({"free_thresh": 0.9}, "free_thresh 0.9 must be below occupied_thresh"),
        ({"mode": "raw"}, "only 'trinary' is supported"),
        ({"image": "missing.pgm"}, "field 'image': .*missing.pgm not found"),
    ],
)
def test_bad_map_files_name_the_field(tmp_path, fields, message):
    path = write_map(tmp_path, two_rooms(), **fields)
    with pytest.raises(DataFileError, match=message):
        load_map(path)


def test_unreadable_maps(tmp_path):
    with pytest.raises(DataFileError, match="map file not found"):
        load_map(tmp_path / "none.yaml")
    path = write_map(tmp_path, two_rooms())
    (tmp_path / "map.pgm").write_bytes(b"not an image")
    with pytest.raises(DataFileError, match="not a readable map image"):
        load_map(path)
    path.write_text("image: [unclosed")
    with pytest.raises(DataFileError, match="cannot read the map file"):
        load_map(path)
    walls = write_map(tmp_path / "walls", np.ones((10, 10), bool))
    with pytest.raises(DataFileError, match="the map has no free cell"):
        load_map(walls)


@pytest.mark.parametrize(
    ("places", "message"),
    [
        ({"home": (7.5, 2.0)}, "place 'home' at \\(7.5, 2.0\\) is outside the map \\(0..6 x 0..4 m\\)"),
        ({"home": (3.0, 0.5)}, "place 'home' at \\(3.0, 0.5\\) is inside a wall"),
        ({"home": (0.25, 2.0)}, "place 'home' at \\(0.25, 2.0\\) is 0.20 m from a wall; the robot needs 0.25 m"),
    ],
)
def test_places_outside_the_map_or_in_walls_are_refused(tmp_path, places, message):
    map_file = write_map(tmp_path, two_rooms())
    with pytest.raises(DataFileError, match=message):
        load_house(map_file, write_places(tmp_path / "places.yaml", places))


def test_malformed_places_files(tmp_path):
    map_file = write_map(tmp_path, two_rooms())
    bad = tmp_path / "places.yaml"
    bad.write_text("places: []\n")
    with pytest.raises(DataFileError, match="field 'places': expected a mapping"):
        load_house(map_file, bad)
    bad.write_text("places:\n  home: {x: one, y: 2}\n")
    with pytest.raises(DataFileError, match="field 'places.home.x': expected a number, got 'one'"):
        load_house(map_file, bad)
