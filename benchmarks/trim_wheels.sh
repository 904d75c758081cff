# Run after `bash ../shared/tools/device-wheels.sh` (from the repo root): moves the wheels no GPU
# run imports (MuJoCo 4's viewer: mujoco_studio, pyopengl, glfw; 12 MB) from .whl to .whl_gui, so
# the tracked tree (~36 MB) and .whl (~27 MB after this, 38 MB before) fit the device's 64 MiB carry.
# Checked on this machine (session 36): mujoco's __init__ imports its renderers inside try/except,
# and no module of brax or mujoco_mjx imports glfw, OpenGL or mujoco_studio (mjx needs trimesh,
# which stays). Used on the GPU machine in session 37 (an H100: halfcheetah and swimmer trained).
mkdir -p .whl_gui
for w in .whl/mujoco_studio-*.whl .whl/pyopengl-*.whl .whl/glfw-*.whl; do [ -e "$w" ] && mv "$w" .whl_gui/; done
du -sh .whl
# Session 40: the tracked tree grew to ~39 MB, so tree + .whl passed 64 MiB. mujoco_mjx's wheel
# carries 6 MB of test models (test_data/barkour_v0, shadow_hand) that nothing here loads; repack
# it without them (and without their RECORD lines, so pip's hash check has nothing to miss).
python3 - <<'PY'
import glob, os, zipfile
drop = ("mujoco/mjx/test_data/barkour_v0/", "mujoco/mjx/test_data/shadow_hand/")
for w in glob.glob(".whl/mujoco_mjx-*.whl"):
    src = zipfile.ZipFile(w)
    if not any(n.startswith(drop) for n in src.namelist()):
        continue
    tmp = w + ".tmp"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename.startswith(drop):
                continue
            data = src.read(info.filename)
            if info.filename.endswith(".dist-info/RECORD"):
                data = b"".join(l for l in data.splitlines(True) if not l.decode().startswith(drop))
            dst.writestr(info, data)
    src.close()
    os.replace(tmp, w)
PY
du -sh .whl
# Session 54: tree (45 MB) + .whl (20.9 MB) passed the carry limit again. distrax imports only
# tensorflow_probability.substrates.jax (plus tfp's python/internal backend and its distributions,
# bijectors, math); repack tfp-nightly without its numpy substrate and its TF-only experimental,
# sts, layers, mcmc and optimizer packages (7.0 -> 3.9 MB). Checked here: distrax's tanh-squashed
# Gaussian samples, and tests/test_sac_disc.py + tests/test_mujoco.py pass with the trimmed wheel.
python3 - <<'PY'
import glob, os, zipfile
drop = tuple("tensorflow_probability/" + d + "/" for d in (
    "substrates/numpy", "python/experimental", "python/sts", "python/layers", "python/mcmc",
    "python/optimizer"))
for w in glob.glob(".whl/tfp_nightly-*.whl"):
    src = zipfile.ZipFile(w)
    if not any(n.startswith(drop) for n in src.namelist()):
        continue
    tmp = w + ".tmp"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename.startswith(drop):
                continue
            data = src.read(info.filename)
            if info.filename.endswith(".dist-info/RECORD"):
                data = b"".join(l for l in data.splitlines(True) if not l.decode().startswith(drop))
            dst.writestr(info, data)
    src.close()
    os.replace(tmp, w)
PY
du -sh .whl
# The carry counts the tracked tree with .whl: print both (session 54: 45.6 + 17.8 MB) and warn
# before the device refuses the call.
python3 - <<'PY'
import os, subprocess
tree = sum(os.path.getsize(f) for f in subprocess.run(["git", "ls-files", "-z"], capture_output=True, text=True).stdout.split("\0") if f and os.path.isfile(f))
whl = sum(e.stat().st_size for e in os.scandir(".whl") if e.is_file())
print(f"carry: tree {tree / 1e6:.1f} MB + .whl {whl / 1e6:.1f} MB = {(tree + whl) / 1e6:.1f} MB (session 54: 65.9 MB was refused, so keep under 64 MB)"
      + ("  WARNING: over 64 MB, the device may refuse it" if tree + whl > 64e6 else ""))
PY
