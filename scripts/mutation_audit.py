"""The hand-mutation audit of issue 20: each one-line bug, applied alone to the source, must make
its test fail (then the file is restored, also on Ctrl-C).

Run from the repository root: ``PYTHONPATH=$PWD/src .venv/bin/python scripts/mutation_audit.py
[M1 M7 ...]`` (default: all). Prints KILLED or SURVIVED per mutation; exit code 1 if any survived.
Run it on a clean tree: the files are rewritten in place while a test runs.
"""
import os
import subprocess
import sys

# (name, file, the code as it is, the bug, the test that must catch it)
A = "tests/test_mutation_audit.py::"
D = "tests/test_distributed.py::"
M = [
    ('M1 slerp long arc', 'src/uwmr/model/sampling.py',
     '    if d < 0.0:\n        q1, d = -q1, -d\n',
     '',
     A + 'test_linear_rotation_takes_the_short_arc_when_the_keys_have_a_negative_dot'),
    ('M2 cubic out-tangent unscaled', 'src/uwmr/model/sampling.py',
     '(s3 - 2 * s2 + s) * td * vals[k, 2]',
     '(s3 - 2 * s2 + s) * vals[k, 2]',
     A + 'test_cubicspline_tangents_are_scaled_by_the_keyframe_interval'),
    ('M3 mesh weights win', 'src/uwmr/model/gltf.py',
     'if nodes[i].weights is None and meshes[nodes[i].mesh].weights:',
     'if meshes[nodes[i].mesh].weights:',
     A + 'test_node_weights_win_over_the_mesh_weights_at_rest'),
    ('M4 normals by plain matrix', 'src/uwmr/shaders/lib/skinning.glsl',
     'vec3 skin_normal(Skin s, vec3 n) { return cofactor(skin_linear(s)) * n; }',
     'vec3 skin_normal(Skin s, vec3 n) { return skin_linear(s) * n; }',
     A + 'test_gpu_skinned_normals_are_the_cofactor_normals_under_non_uniform_scale'),
    ('M5 band gain unweighted', 'src/uwmr/analysis/itm.py',
     'np.clip(2.0 * b[:r1], 0.0, 1.0) * wrow[:r1, None]',
     'np.clip(2.0 * b[:r1], 0.0, 1.0) * (wrow[:r1, None] > 0)',
     A + 'test_expansion_gain_in_the_horizon_band_is_scaled_by_the_latitude_weight'),
    ('M6 chunks shifted a frame', 'src/uwmr/distributed/join.py',
     'shift = round(frames / rate / src.time_base)',
     'shift = round((frames + 1) / rate / src.time_base)',
     D + 'test_joined_chunks_keep_the_timestamps_of_one_process'),
    ('M7 split audio from 0', 'src/uwmr/distributed/__init__.py',
     'audio_start=scene.video.start,',
     'audio_start=0.0,',
     D + 'test_split_audio_from_video_start_is_the_one_process_audio_sample_by_sample'),
    ('M8 Gerstner direction not normalised', 'src/uwmr/water/gerstner.py',
     'return dx / n, dz / n, w, a, q, phi',
     'return dx, dz, w, a, q, phi',
     A + 'test_gerstner_direction_is_normalised'),
    ('M9 godrays.steps fixed at 8', 'src/uwmr/render/godrays.py',
     'set_uniform(p, "u_steps", g.steps)',
     'set_uniform(p, "u_steps", 8)',
     A + 'test_godray_steps_set_the_march_resolution'),
    ('M10 fog range divides by end', 'src/uwmr/shaders/lib/fog.glsl',
     '(dist - u_fog_range.x) / (u_fog_range.y - u_fog_range.x)',
     '(dist - u_fog_range.x) / u_fog_range.y',
     A + 'test_fog_mixes_each_object_by_its_own_distance'),
    ('M11 top face transposed', 'src/uwmr/shaders/lib/cube_layers.glsl',
     '    vec2 tile = vec2(face % 3, face / 3);',
     '    if (face == 4) ndc = ndc.yx;\n    vec2 tile = vec2(face % 3, face / 3);',
     A + 'test_top_cube_face_puts_objects_at_their_azimuths'),
    ('M12 right eye offset halved', 'src/uwmr/render/equirect.py',
     'return [-ipd / 2.0, ipd / 2.0]',
     'return [-ipd / 2.0, ipd / 4.0]',
     A + 'test_each_stereo_eye_sees_a_near_object_from_its_own_side'),
    ('M13 removal at the threshold', 'src/uwmr/analysis/frame.py',
     'level = min(det.mu + removal_k * det.sigma, det.threshold)',
     'level = det.threshold',
     A + 'test_sun_region_is_cut_down_to_the_removal_level'),
]
sel = sys.argv[1:]
survived = 0
for name, f, old, new, test in M:
    if sel and name.split()[0] not in sel:
        continue
    src = open(f).read()
    assert src.count(old) == 1, (name, src.count(old))
    open(f, "w").write(src.replace(old, new))
    try:
        r = subprocess.run([".venv/bin/python", "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", test],
                           capture_output=True, text=True, env={**os.environ, "PYTHONPATH": os.getcwd() + "/src"})
        last = [line for line in r.stdout.splitlines() if "passed" in line or "failed" in line or "error" in line]
        verdict = "KILLED" if r.returncode != 0 else "SURVIVED"
        print(f"{name}: {verdict} ({last[-1] if last else r.returncode})", flush=True)
        survived += r.returncode == 0
    finally:
        open(f, "w").write(src)
sys.exit(1 if survived else 0)
