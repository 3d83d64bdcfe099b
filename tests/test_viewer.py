"""The toolkit window: its actions on a headless context (the panel calls exactly these), and the
real window under Xvfb (a screenshot, a dropped bad file, an export while it runs)."""

import dataclasses
import os
import shutil
import subprocess
import sys

import av
import numpy as np
import pytest

from uwmr import api
from uwmr.scene import load_scene

from .test_render import sphere_model

pytest.importorskip("imgui_bundle", reason="imgui-bundle is not installed")
from uwmr.viewer.state import ViewerState  # noqa: E402


@pytest.fixture
def state(ctx):
    s = ViewerState(ctx, api.build_scene(size="160x90"))
    s.playing = False
    s.t = 1.0
    yield s
    s.release()


def small_video(path, w=64, h=32, frames=6):
    with av.open(str(path), "w") as c:
        s = c.add_stream("libx264", rate=10)
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        for i in range(frames):
            img = np.full((h, w, 3), 30 + 20 * i, np.uint8)
            for pkt in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(pkt)
        for pkt in s.encode():
            c.mux(pkt)
    return path


def differs(a, b, share=0.002):
    return (np.abs(a[..., :3].astype(int) - b[..., :3]).max(-1) > 2).mean() > share


def test_changing_fog_end_changes_the_next_frame(state):
    before = state.render(readback=True)
    assert state.set("fog.end", 2.5)
    after = state.render(readback=True)
    assert differs(before, after)
    assert not state.set("fog.end", 1.0)  # must stay beyond fog.start (2 m)
    assert "fog.end" in state.errors[0]


def test_rebuilding_parameters_apply_in_place(state):
    a = state.render(readback=True)
    for key, value in (("caustics.grid", 64), ("water.resolution", 64), ("godrays.scale", 0.5),
                       ("lighting.shadow_map_size", 512), ("particles.count", 50), ("water.seed", 7)):
        assert state.set(key, value), state.errors
    b = state.render(readback=True)
    assert b.shape == a.shape and differs(a, b)
    assert state.renderer.caustics.grid == 64 and state.renderer.water.resolution == 64


def test_preset_saved_from_the_window_renders_the_same_with_still(state, tmp_path):
    for key, value in (("fog.end", 6.0), ("camera.yaw", 25.0), ("caustics.intensity", 2.0),
                       ("lighting.ambient_intensity", 1.1)):
        assert state.set(key, value)
    preview = state.render(readback=True)
    preset = tmp_path / "presets" / "look.toml"
    preset.parent.mkdir()
    assert state.save_preset(preset)
    still = api.render_still(load_scene(preset), tmp_path / "still.png", t=0.0, ctx=state.ctx)
    diff = np.abs(preview[..., :3].astype(int) - still[..., :3]).max(-1)
    assert (diff > 3).mean() <= 0.005
    # The preset is the same file uwmr render reads, with paths that resolve from its folder.
    loaded = load_scene(preset)
    assert loaded.resolve(loaded.video.path).is_file()
    assert all(loaded.resolve(o.model).is_file() for o in loaded.objects)


def test_dropped_files_load_and_bad_ones_show_an_error(state, tmp_path):
    video = small_video(tmp_path / "clip.mp4")
    state.drop([str(video)])
    assert state.scene.video.path == str(video.resolve()) and not state.errors
    assert state.render(readback=True) is not None
    bad = tmp_path / "broken.mp4"
    bad.write_bytes(b"\x00" * 64)
    state.drop([str(bad)])
    assert state.errors and "broken.mp4" in state.errors[0]
    assert state.scene.video.path == str(video.resolve())  # the good video keeps playing
    state.drop([str(tmp_path / "notes.txt")])
    assert "notes.txt" in state.errors[0]
    n = len(state.scene.objects)
    state.drop([str(sphere_model(tmp_path / "ball.glb"))])
    assert len(state.scene.objects) == n + 1 and state.selected == n
    broken = tmp_path / "broken.glb"
    broken.write_bytes(b"glTF junk")
    state.drop([str(broken)])
    assert len(state.scene.objects) == n + 1 and "broken.glb" in state.errors[0]
    assert state.render(readback=True) is not None  # still running


def test_look_zoom_and_remove(state):
    yaw, fov = state.scene.camera.yaw, state.scene.camera.fov
    state.look(0.1, 0.0)
    assert state.scene.camera.yaw == pytest.approx(yaw - 0.1 * fov)
    state.zoom(3)
    assert state.scene.camera.fov < fov
    state.zoom(-1000)
    assert state.scene.camera.fov == 150.0
    n = len(state.scene.objects)
    state.remove_object(0)
    assert len(state.scene.objects) == n - 1


def test_food_draws_the_fish_and_a_grabbed_fish_follows_the_pointer(state):
    state.t = 2.0
    before = [d.pose.model_matrix[:3, 3] for d in state.renderer.draws(4.0)]
    state.drop_food(0.5, 0.2)
    food = state.interaction.food[0]
    after = [d.pose.model_matrix[:3, 3] for d in state.renderer.draws(4.0)]  # 2 s after the food
    for b, a in zip(before, after):
        assert np.linalg.norm(a - food) < np.linalg.norm(b - food) - 0.3
    # Long after, they swim their own paths again.
    late = [d.pose.model_matrix[:3, 3] for d in state.renderer.draws(20.0)]
    state.interaction.food = None
    free = [d.pose.model_matrix[:3, 3] for d in state.renderer.draws(20.0)]
    assert np.allclose(late, free)

    # Grab the fish drawn nearest the centre of the view and move it to the right.
    cam = state.camera()
    vp = cam.view_proj()
    p = vp @ np.append(state.renderer.draws(state.t)[0].pose.model_matrix[:3, 3], 1.0)
    ndc = p[:2] / p[3]
    assert state.grab(*ndc)
    i = state.selected
    state.drag_grabbed(ndc[0] + 0.3, ndc[1])
    moved = np.asarray(state.scene.objects[i].position)
    assert (np.linalg.inv(cam.view()) @ np.append(moved, 1))[0] != 0
    assert (cam.view() @ np.append(moved, 1.0))[0] > 0.1  # to the right in the view
    state.release_grab()
    assert state.interaction.grabbed is None
    assert state.grab(5.0, 5.0) is False  # nothing there


def test_export_runs_while_the_window_keeps_drawing(state, tmp_path):
    out = tmp_path / "export.mp4"
    assert state.start_export(out, duration=0.4)
    frames = 0
    while not state.export.finished:
        state.step(0.05)
        state.render()
        frames += 1
        assert frames < 2000
    assert state.export.error is None
    assert frames >= 3
    assert state.export.done == state.export.total == 12
    with av.open(str(out)) as c:
        assert sum(1 for _ in c.decode(video=0)) == 12
    assert not list(tmp_path.glob(".*part*"))
    assert not state.start_export(tmp_path / "x.avi")
    assert "x.avi" in state.errors[0]


XVFB = shutil.which("xvfb-run")


def run_window(*args, timeout=240):
    env = dict(os.environ)
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1600x900x24", sys.executable, "-m", "uwmr", "view", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)


@pytest.mark.window
@pytest.mark.slow
@pytest.mark.skipif(XVFB is None, reason="xvfb-run is not installed (Debian package xvfb)")
def test_window_screenshot_shows_the_panel_and_the_preview(tmp_path):
    from PIL import Image
    shot = tmp_path / "window.png"
    bad = tmp_path / "broken.mp4"
    bad.write_bytes(b"\x00" * 64)
    r = run_window("--size", "640x360", "--frames", "12", "--screenshot", str(shot), "--drop", str(bad),
                   "--export", str(tmp_path / "from-window.mp4"))
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert img.shape == (900, 1600, 3)
    assert img.std() > 10  # not blank
    panel, preview = img[50:850, 10:420], img[20:300, 460:900]
    assert preview.std() > 10 and panel.std() > 10
    assert np.abs(panel.mean((0, 1)) - preview.mean((0, 1))).max() > 10  # the video is not the panel
    # The dropped bad file became a message in the window, which kept running to its last frame.
    assert "shown in the window:" in r.stdout and "broken.mp4" in r.stdout
    assert "12 frames" in r.stdout
    import re
    drawn = int(re.search(r"frames drawn during the export: (\d+)", r.stdout).group(1))
    assert drawn >= 3  # the window kept drawing while the export ran in its own process
    # Closing the window cancelled the unfinished export: nothing half-written is left.
    assert not list(tmp_path.glob("*part*")) and not list(tmp_path.glob(".*part*"))


def test_before_after_split_shows_the_video_alone_on_the_left(state):
    full = state.render(readback=True)
    state.renderer.options.split = 0.5
    split = state.render(readback=True)
    state.set("lighting.mode", "mr360")
    for e in ("caustics", "godrays", "fog", "particles"):
        state.set(f"{e}.enabled", False)
    state.scene.objects.clear()
    plain = state.render(readback=True)
    w = full.shape[1]
    assert np.array_equal(split[:, w // 2 + 1:], full[:, w // 2 + 1:])
    assert np.abs(split[:, : w // 2 - 1].astype(int) - plain[:, : w // 2 - 1]).max() <= 1
    assert differs(split[:, : w // 2 - 1], full[:, : w // 2 - 1])


def test_preset_round_trip_in_the_window(state, tmp_path):
    state.set("water.direction", 45.0)
    state.set("lighting.mode", "mr360")
    assert state.save_preset(tmp_path / "p.toml")
    state.set("water.direction", 0.0)
    state.set("lighting.mode", "naive")
    assert state.load_preset(tmp_path / "p.toml")
    assert state.scene.water.direction == 45.0 and state.scene.lighting.mode == "mr360"
    assert state.render(readback=True) is not None
    bad = tmp_path / "bad.toml"
    bad.write_text("[fog]\nend = -3\n")
    assert not state.load_preset(bad)
    assert "fog.end" in state.errors[0] and state.scene.water.direction == 45.0


def test_clip_controls_and_picking_follow_the_posed_mesh(state, tmp_path):
    """A rigged model added in the window: its clips are listed, a wrong clip is refused and rolled
    back, the clip time is shown, and picking finds the bent tip where the posed mesh is."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    import gltf_factory as gf

    builder, _ = gf.make_two_bone(np.uint8)
    path = builder.write(tmp_path / "strip.glb")
    state.scene.objects = []
    state.scene.camera.yaw, state.scene.camera.pitch, state.scene.camera.fov = 0.0, 0.0, 60.0
    assert state.add_model(path)
    i = state.selected
    obj = state.scene.objects[i]
    assert obj.fit == 0.5 and obj.rotation == [0.0, 0.0, 0.0]  # the strip's longest side is along X
    obj.position = [0.0, 0.0, -1.5]
    assert state.clip_names(i) == ["bend"]
    assert not state.set_object(i, "clip", "Nope")
    assert "'Nope' is not a clip of strip.glb; its clips: 'bend'" in state.errors[-1]
    assert obj.clip == ""
    state.t = 0.9
    assert state.clip_status(i) == "bend  0.90 / 1.00 s"
    # The strip (0.5 m, centred on its position) bends its right half up by 81° at t = 0.9.
    cam = state.camera()
    vp = cam.view_proj()
    draw = state.renderer.draws(state.t)[0]
    tip = np.concatenate(state.renderer.posed_vertices(draw)).max(axis=0)  # the raised tip, top right
    straight_tip = np.array([0.25, 0.0, -1.5])  # where the tip is in the rest pose
    def ndc(p):
        return (vp @ np.append(p, 1.0))[:2] / (vp @ np.append(p, 1.0))[3]

    assert tip[1] > 0.15
    assert state.pick(*ndc(tip), radius=0.03) == i
    assert state.pick(*ndc(straight_tip), radius=0.03) is None
    assert state.set_object(i, "clip", "none")
    assert state.clip_status(i) == "rest pose"
    assert state.pick(*ndc(straight_tip), radius=0.03) == i


def _startup_cases(tmp_path):
    """(arguments, the file or key the one error line must name) for bad start-up inputs."""
    flat = small_video(tmp_path / "flat.mp4", w=64, h=36)  # 16:9 and under 64 px high
    notes = tmp_path / "notes.dat"  # not a video FFmpeg can open (a 1:1 photo is auto top-bottom now)
    notes.write_text("not a video\n")
    scene = tmp_path / "gone.toml"
    scene.write_text('[video]\npath = "gone.mp4"\n')
    return [(["--video", str(tmp_path / "nosuch.mp4")], "nosuch.mp4: no such file"),
            (["--model", str(tmp_path / "nosuch.glb")], "nosuch.glb: no such model file"),
            (["--video", str(flat)], "flat.mp4: each eye is 64x36"),
            (["--video", str(notes)], "notes.dat: unsupported file type '.dat'"),
            ([str(scene)], "gone.toml: video.path:")]


@pytest.mark.window
@pytest.mark.skipif(XVFB is None, reason="xvfb-run is not installed (Debian package xvfb)")
def test_window_start_up_errors_name_the_file(tmp_path):
    for args, named in _startup_cases(tmp_path):
        r = run_window(*args, "--frames", "2", timeout=120)
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("uwmr: error: "), (args, r.stderr)
        assert named in lines[0] and "could not open the window" not in lines[0], (args, lines)


@pytest.mark.window
def test_window_without_a_display_is_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "uwmr", "view", "--frames", "2"], capture_output=True,
                       text=True, timeout=120, env=env, cwd=tmp_path)
    assert r.returncode == 2
    out = (r.stdout + r.stderr).strip().splitlines()
    assert len(out) == 1, out
    assert out[0].startswith("uwmr: error: could not open the window") and "DISPLAY" in out[0]


def test_panel_labels_fit_beside_their_widgets(monkeypatch):
    """Every schema field's widget and label end inside the panel (a headless ImGui frame), and
    the ones the schema says have no effect in the scene are greyed out."""
    from imgui_bundle import imgui

    from uwmr.scene import SECTIONS, ObjectParams, Scene, is_active
    from uwmr.viewer import panel

    scene = Scene(objects=[ObjectParams(model="fish.glb")])

    class Fields:  # the ViewerState calls and the scene the sections use
        def get(self, key):
            section, name = key.split(".")
            return getattr(getattr(scene, section), name)

        set = set_object = staticmethod(lambda *a: None)
        clip_names = staticmethod(lambda i: ["Fish_Armature|Swimming_Normal"])  # the clip drop-down
        clip_status = staticmethod(lambda i: "rest pose")

    Fields.scene = scene
    ends, greyed = [], set()
    field_widget = panel._field_widget

    def recorded(label, *args):
        out = field_widget(label, *args)
        right = imgui.get_window_pos().x + imgui.get_window_size().x - imgui.get_style().window_padding.x
        ends.append((label, imgui.get_item_rect_max().x, right))
        if imgui.get_style().alpha < 1.0:  # imgui.begin_disabled dims what it holds
            greyed.add(label)
        return out

    monkeypatch.setattr(panel, "_field_widget", recorded)
    context = imgui.create_context()
    try:
        io = imgui.get_io()
        io.set_ini_filename(None)  # no imgui.ini in the working folder
        io.display_size = imgui.ImVec2(1600, 900)
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures.value  # no GL: fonts stay on the CPU
        imgui.new_frame()
        imgui.begin("panel test", None, imgui.WindowFlags_.no_decoration.value)
        imgui.begin_child("panel", imgui.ImVec2(panel.PANEL_WIDTH, 800), imgui.ChildFlags_.borders.value)
        for section in SECTIONS:
            panel._section(Fields(), section)
        p = panel.Panel.__new__(panel.Panel)
        p.state = Fields()
        p.state.scene, p.state.selected = scene, 0
        p.draw_objects()
        imgui.end_child()
        imgui.end()
        imgui.end_frame()
    finally:
        imgui.destroy_context(context)
    names = {f.name for cls in SECTIONS.values() for f in dataclasses.fields(cls)} | {
        f.name for f in dataclasses.fields(ObjectParams)}
    assert {label for label, _, _ in ends} >= names - {"mode", "path", "model"}
    cut = [label for label, end, right in ends if end > right + 0.5]
    assert not cut, f"labels cut off at the panel's edge: {cut}"
    # The default scene: the sun is detected, the output mono and perspective, the fish not swimming.
    keys = [f"{s}.{f.name}" for s, cls in SECTIONS.items() for f in dataclasses.fields(cls)] + [
        f"objects.0.{f.name}" for f in dataclasses.fields(ObjectParams)]
    unique = {k for k in keys if sum(j.rsplit(".", 1)[1] == k.rsplit(".", 1)[1] for j in keys) == 1}
    assert {k.rsplit(".", 1)[1] for k in unique if not is_active(scene, k)} == {label for label in greyed if any(
        k.endswith("." + label) for k in unique)}
    assert {"sun_direction", "manual_sun_irradiance", "naive_ambient", "ipd", "eye", "swim_speed"} <= greyed
    assert not {"sun_smoothing", "yaw", "end", "phase_g", "clip_speed"} & greyed
