# Run after `bash ../shared/tools/device-wheels.sh` (from the repo root): moves the wheels no GPU
# run imports (MuJoCo 4's viewer: mujoco_studio, pyopengl, glfw; 12 MB) from .whl to .whl_gui, so
# the tracked tree (~36 MB) and .whl (~27 MB after this, 38 MB before) fit the device's 64 MiB carry.
# Checked on this machine (session 36): mujoco's __init__ imports its renderers inside try/except,
# and no module of brax or mujoco_mjx imports glfw, OpenGL or mujoco_studio (mjx needs trimesh,
# which stays). Used on the GPU machine in session 37 (an H100: halfcheetah and swimmer trained).
mkdir -p .whl_gui
for w in .whl/mujoco_studio-*.whl .whl/pyopengl-*.whl .whl/glfw-*.whl; do [ -e "$w" ] && mv "$w" .whl_gui/; done
du -sh .whl
