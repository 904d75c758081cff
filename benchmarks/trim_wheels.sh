# Run after `bash ../shared/tools/device-wheels.sh` (from the repo root): moves the wheels no GPU
# run imports (MuJoCo 4's viewer: mujoco_studio, pyopengl, glfw; 12 MB) from .whl to .whl_gui, so
# the tracked tree (~36 MB) and .whl (~27 MB after this, 38 MB before) fit the device's 64 MiB carry.
# Checked on this machine (session 36): mujoco's __init__ imports its renderers inside try/except,
# and no module of brax or mujoco_mjx imports glfw, OpenGL or mujoco_studio (mjx needs trimesh,
# which stays). Used on the GPU machine in session 37 (an H100: halfcheetah and swimmer trained).
mkdir -p .whl_gui
for w in .whl/mujoco_studio-*.whl .whl/pyopengl-*.whl .whl/glfw-*.whl; do [ -e "$w" ] && mv "$w" .whl_gui/; done
du -sh .whl
# Then two wheels are repacked without folders nothing here loads (and without their RECORD lines,
# so pip's hash check has nothing to miss):
# - Session 40 (the tree grew to ~39 MB): mujoco_mjx's 6 MB of test models (test_data/barkour_v0,
#   shadow_hand).
# - Session 54 (tree 45 MB + .whl 20.9 MB was refused): tfp-nightly's numpy substrate and its
#   TF-only experimental, sts, layers, mcmc and optimizer packages (7.0 -> 3.9 MB). distrax imports
#   only tensorflow_probability.substrates.jax (with tfp's python/internal backend, distributions,
#   bijectors and math). Checked here: distrax's tanh-squashed Gaussian samples, and
#   tests/test_sac_disc.py + tests/test_mujoco.py pass with the trimmed wheel; session 54's GPU
#   runs trained with it.
# Last, the carry's size (tree + .whl) is printed, with a warning above 64 MB.
python3 - <<'PY'
import glob, os, subprocess, zipfile


def repack(pattern, drop):
    for w in glob.glob(pattern):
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


repack(".whl/mujoco_mjx-*.whl", ("mujoco/mjx/test_data/barkour_v0/", "mujoco/mjx/test_data/shadow_hand/"))
repack(".whl/tfp_nightly-*.whl", tuple("tensorflow_probability/" + d + "/" for d in (
    "substrates/numpy", "python/experimental", "python/sts", "python/layers", "python/mcmc",
    "python/optimizer")))

files = subprocess.run(["git", "ls-files", "-z"], capture_output=True, text=True).stdout.split("\0")
tree = sum(os.path.getsize(f) for f in files if f and os.path.isfile(f))
whl = sum(e.stat().st_size for e in os.scandir(".whl") if e.is_file())
print(f"carry: tree {tree / 1e6:.1f} MB + .whl {whl / 1e6:.1f} MB = {(tree + whl) / 1e6:.1f} MB"
      " (session 54: 65.9 MB was refused, so keep under 64 MB)"
      + ("  WARNING: over 64 MB, the device may refuse it" if tree + whl > 64e6 else ""))
PY
du -sh .whl
