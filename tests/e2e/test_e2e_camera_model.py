"""The page's camera model (web/static/camera.js) projects as OpenCV does, lens included."""

from __future__ import annotations

import numpy as np
import pytest
from browser import ImageCamera
from lenses import LENS, RATIONAL, slanted_rot

from touchteleop.camera.model import CameraModel


@pytest.fixture(scope="module")
def page(browser, server):
    ctx = browser.new_context()
    pg = ctx.new_page()
    pg.goto(server.page_url)  # sets the access cookie the module import needs
    yield pg
    ctx.close()


def js_project(page, cam: dict, points) -> np.ndarray:
    return np.array(page.evaluate(
        "async ([cam, pts]) => { const { Camera } = await import('/static/camera.js');"
        " const c = new Camera(cam); return pts.map((p) => c.project(p)); }", [cam, [list(p) for p in points]]))


def in_view_points(cam: CameraModel, n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    pts = []
    while len(pts) < n:
        p = rng.uniform([0.0, -0.6, 0.0], [0.9, 0.6, 0.2])
        if all(0 <= x <= 1 for x in cam.project(p)):
            pts.append(p)
    return pts


@pytest.mark.parametrize("lens", [LENS, RATIONAL], ids=["5-term", "rational"])
def test_the_page_projects_through_the_lens_as_opencv_does(page, lens):
    cam = CameraModel(lens, np.array([0.42, -0.03, 1.2]), slanted_rot())
    served = cam.public()
    pts = in_view_points(cam, 60, 3)
    ours = js_project(page, served, pts)
    cv = ImageCamera(served)
    assert ours == pytest.approx(np.array([cv.project(p) for p in pts]), abs=1e-9)


def test_the_page_projects_the_served_sim_camera_as_the_server_maps(page, server):
    served = server.config()["camera"]
    cam = CameraModel.from_public(served)
    pts = in_view_points(cam, 30, 4)
    assert js_project(page, served, pts) == pytest.approx(np.array([cam.project(p) for p in pts]), abs=1e-12)
    old_view = {k: served[k] for k in ("width", "height", "fovy_deg", "pos", "xmat")}  # a recording's view
    assert js_project(page, old_view, pts) == pytest.approx(np.array([cam.project(p) for p in pts]), abs=1e-12)


def test_a_straight_world_line_is_drawn_bent_by_the_lens(page):
    cam = CameraModel(LENS, np.array([0.42, -0.03, 1.2]), slanted_rot(0.0, 0.0))
    a, b = [0.85, -0.75, 0.0], [0.85, 0.7, 0.0]  # near the image's top edge, where barrel bends most
    script = ("async ([cam, a, b]) => { const { Camera } = await import('/static/camera.js');"
              " return new Camera(cam).projectPolyline([a, b]); }")
    bent = np.array(page.evaluate(script, [cam.public(), a, b]))
    assert len(bent) > 50
    assert bent[0] == pytest.approx(cam.project(np.array(a)), abs=1e-12)
    assert bent[-1] == pytest.approx(cam.project(np.array(b)), abs=1e-12)
    chord = bent[-1] - bent[0]
    normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
    sag_px = np.max(np.abs((bent - bent[0]) @ normal)) * LENS.height
    assert sag_px > 20  # a visible curve, drawn as one
    for uv in bent:  # every vertex is the image of a point on the world line
        assert cam.to_plane(*uv, 0.0)[0] == pytest.approx(0.85, abs=1e-9)
    ideal = CameraModel.from_public({**cam.public(), "dist": []})
    straight = page.evaluate(script, [ideal.public(), a, b])
    assert len(straight) == 2


@pytest.mark.parametrize("lens", [LENS, RATIONAL], ids=["5-term", "rational"])
def test_the_page_maps_an_image_point_to_the_surface_as_the_server_does(page, lens):
    """The reach check's inverse (camera.js toPlane): the lens undone, the ray met with the plane."""
    cam = CameraModel(lens, np.array([0.42, -0.03, 1.2]), slanted_rot())
    pts = in_view_points(cam, 30, 5)
    uvs = [cam.project(np.array([p[0], p[1], 0.05])) for p in pts]
    ours = np.array(page.evaluate(
        "async ([cam, uvs]) => { const { Camera } = await import('/static/camera.js');"
        " const c = new Camera(cam); return uvs.map(([u, v]) => c.toPlane(u, v, 0.05)); }",
        [cam.public(), [list(map(float, uv)) for uv in uvs]]))
    assert ours == pytest.approx(np.array([cam.to_plane(*uv, 0.05)[:2] for uv in uvs]), abs=1e-7)
