"""AprilTag bitmaps and the board texture: real codes, decodable, and shown in MuJoCo with the right orientation
and scale (checked by detecting the tags in an overhead render)."""

import math

import cv2
import mujoco
import numpy as np
import pupil_apriltags
import pytest

from rx200_learn.sim.textures import board_mjcf, board_texture, save_png, tag_bitmap, tag_geometry, tag_image
from rx200_learn.vision.board import TAG_FAMILIES, load_board

GEOMETRY = {"tagStandard41h12": (9, 5), "tag36h11": (10, 8)}


def _detect(gray: np.ndarray, family: str) -> dict:
    det = pupil_apriltags.Detector(families=family, quad_decimate=1.0)
    return {d.tag_id: d for d in det.detect(np.ascontiguousarray(gray))}


@pytest.mark.parametrize("family", TAG_FAMILIES)
def test_tag_bitmap_shape_values_and_border(family):
    tw, wb = GEOMETRY[family]
    assert tag_geometry(family) == (tw, wb)
    im = tag_bitmap(family, 1)
    assert im.shape == (tw, tw) and im.dtype == np.uint8
    assert set(np.unique(im)) <= {0, 255}
    b = (tw - wb) // 2

    def ring(k):                      # the k-th square ring of modules from the outside
        return np.concatenate([im[k, k:tw - k], im[tw - 1 - k, k:tw - k], im[k:tw - k, k], im[k:tw - k, tw - 1 - k]])

    if family == "tag36h11":          # white outer ring, black detection border
        assert np.all(ring(0) == 255) and np.all(ring(b) == 0)
    else:                             # reversed border: black ring outside a white detection border, data outermost
        assert np.all(ring(b - 1) == 0) and np.all(ring(b) == 255)
        assert not np.all(ring(0) == 255)
        assert tag_image(family, 1).shape == (tw + 2, tw + 2)
    bitmaps = {i: tag_bitmap(family, i).tobytes() for i in range(10)}
    assert len(set(bitmaps.values())) == 10


def test_tag_bitmap_errors():
    with pytest.raises(ValueError, match="family"):
        tag_bitmap("tag99h1", 1)
    with pytest.raises(ValueError, match="family"):
        tag_geometry("tag16h5")
    with pytest.raises(ValueError, match="out of range"):
        tag_bitmap("tag36h11", 587)           # the family has 587 codes
    with pytest.raises(ValueError, match="out of range"):
        tag_bitmap("tagStandard41h12", -1)
    with pytest.raises(ValueError, match="integer"):
        tag_bitmap("tag36h11", 1.0)


def test_tag36h11_matches_opencv_dictionary():
    """Independent source for the codes: OpenCV's DICT_APRILTAG_36h11 (it draws them rotated by 180 degrees)."""
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    for i in range(1, 5):
        ours = tag_bitmap("tag36h11", i)[1:-1, 1:-1]
        assert np.array_equal(np.rot90(ours, 2), cv2.aruco.generateImageMarker(d, i, 8, borderBits=1))


@pytest.mark.parametrize("family", TAG_FAMILIES)
def test_tag_bitmaps_decode(family):
    k, pad = 12, 30
    for i in (1, 2, 3, 4):
        img = np.pad(np.kron(tag_image(family, i), np.ones((k, k), np.uint8)), pad, constant_values=255)
        found = _detect(img, family)
        assert list(found) == [i]
        # upright: corners come back bottom-left, bottom-right, top-right, top-left (image y down)
        c = found[i].corners
        assert c[0, 1] > c[3, 1] and c[1, 1] > c[2, 1] and c[1, 0] > c[0, 0] and c[2, 0] > c[3, 0]


@pytest.mark.parametrize("family", TAG_FAMILIES)
def test_board_texture_layout(family):
    board = load_board(family=family)
    s = 2.0
    img = board_texture(board, s)
    (x0, x1), (y0, y1) = board.x_range, board.y_range
    assert img.shape == (round((y1 - y0) * s), round((x1 - x0) * s), 3) and img.dtype == np.uint8

    def px(x, y):                      # pixel (row, col) holding world point (x, y) mm
        return int((y1 - y) * s), int((x - x0) * s)

    base = np.rint(255 * np.asarray(board.colour))
    grid = np.rint(255 * np.asarray(board.grid_colour))
    assert np.array_equal(img[px(-475, 0)], base)                  # between lines
    assert np.array_equal(img[px(-450, 0)], grid)                  # on x = -450
    assert np.array_equal(img[px(-475, 25)], grid)                 # on y = 25
    # tag 1, upright: its bitmap row 0 lies toward +y; detection border exactly ``size`` mm wide
    tw, wb = tag_geometry(family)
    m = board.tags.size / wb
    tx, ty, _ = board.tags.centre(1)
    bm = tag_bitmap(family, 1)
    for r in range(tw):
        for c in range(tw):
            x, y = tx + (c - tw / 2 + 0.5) * m, ty - (r - tw / 2 + 0.5) * m
            assert img[px(x, y)][0] == bm[r, c]
    if family == "tagStandard41h12":   # white margin of one module around the data ring
        assert np.all(img[px(tx - tw / 2 * m - m / 2, ty)] == 255)


@pytest.fixture(scope="module")
def renderer_size():
    return 720, 1280


@pytest.mark.parametrize(("family", "geom"), [("tagStandard41h12", "box"), ("tag36h11", "box"),
                                              ("tagStandard41h12", "plane")])
def test_board_in_mujoco_render(tmp_path, renderer_size, family, geom):
    board = load_board(family=family)
    png = save_png(board_texture(board), tmp_path / "board.png")
    assert cv2.imread(str(png)).shape[:2] == (1300, 2000)
    asset, board_geom = board_mjcf(board, str(png), geom=geom)
    if geom == "plane":                # the plane lies on an untextured board box
        hx, hy = (v / 2000 for v in board.size)
        hz = board.thickness / 2000
        board_geom += f'<geom type="box" pos="{board.centre[0] / 1000} {board.centre[1] / 1000} {-hz}" ' \
                      f'size="{hx} {hy} {hz}" rgba=".5 .5 .5 1"/>'
    h, w = renderer_size
    cam_pos, fovy = np.array([0.0, 0.15, 1.0]), 45.0
    xml = f"""<mujoco>
      <visual><quality shadowsize="0" offsamples="0"/><global offwidth="{w}" offheight="{h}"/></visual>
      <asset>{asset}</asset>
      <worldbody>
        <light pos="0 0.15 3" dir="0 0 -1" directional="true"/>
        {board_geom}
        <camera name="top" pos="{cam_pos[0]} {cam_pos[1]} {cam_pos[2]}" xyaxes="1 0 0 0 1 0" fovy="{fovy}"/>
      </worldbody>
    </mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, h, w) as r:
        r.update_scene(data, "top")
        rgb = r.render()
    found = _detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), family)
    assert sorted(found) == sorted(board.tags.ids)

    f = (h / 2) / math.tan(math.radians(fovy) / 2)    # square pixels, principal point at the image centre

    def project(p_mm):                                 # camera x = world +x, image up = world +y
        d = np.asarray(p_mm, float) / 1000 - cam_pos
        return np.array([w / 2 + f * d[0] / -d[2], h / 2 - f * d[1] / -d[2]])

    for tid, det in found.items():
        assert np.linalg.norm(det.center - project(board.tags.centre(tid))) < 3.0
        # pupil-apriltags' corner order is TagLayout.corners' order
        proj = np.array([project(c) for c in board.tags.corners(tid)])
        assert np.abs(det.corners - proj).max() < 3.0
