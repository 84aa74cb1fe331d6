"""simrun's main job side by side with MuJoCo's official Python renderer drawing the same
frames alone.

simrun runs `--traj circle` whole (load, simulate, draw 240 frames at 640x480, encode PNGs and
the GIF, write the report); the official renderer (`mujoco.Renderer`, current MuJoCo from PyPI,
EGL on llvmpipe) only draws and reads back the same 240 poses of the same model (models/ur5e.xml,
its 2x multisampling and 1024 shadow map), taken from the run's metrics.csv at the frame times,
from MuJoCo's default free camera. Runs alternate; medians are printed.

    python3 -m venv target/mujoco-venv && target/mujoco-venv/bin/pip install mujoco
    cargo build --release
    target/mujoco-venv/bin/python examples/official_render.py [RUNS] [-- SIMRUN FLAGS...]
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("EGL_PLATFORM", "surfaceless")

import mujoco  # noqa: E402  (after the GL choice)
import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIMRUN = os.path.join(ROOT, "target", "release", "simrun")
MODEL = os.path.join(ROOT, "models", "ur5e.xml")
FPS = 60.0


def run_simrun(out, flags):
    """Wall time (s) of one whole simrun run into `out`."""
    began = time.perf_counter()
    subprocess.run([SIMRUN, "--traj", "circle", "-q", "--out", out, *flags], check=True)
    return time.perf_counter() - began


def poses(metrics_csv, nq):
    """The joint positions at the frame times, from the run's per-tick log."""
    table = np.genfromtxt(metrics_csv, delimiter=",", names=True)
    t = table["t"]
    q = np.stack([table[f"q{j}"] for j in range(nq)], axis=1)
    frames = int(round(t[-1] * FPS)) or 1
    return [q[np.searchsorted(t, k / FPS - 1e-9)] for k in range(frames)]


def run_official(model, frames):
    """Wall time (s) of drawing and reading back every frame with mujoco.Renderer."""
    data = mujoco.MjData(model)
    began = time.perf_counter()
    with mujoco.Renderer(model, height=480, width=640) as renderer:
        for q in frames:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data)
            renderer.render()
    return time.perf_counter() - began


def main():
    args = sys.argv[1:]
    flags = args[args.index("--") + 1 :] if "--" in args else []
    args = args[: args.index("--")] if "--" in args else args
    runs = int(args[0]) if args else 3
    model = mujoco.MjModel.from_xml_path(MODEL)
    simrun_s, official_s = [], []
    with tempfile.TemporaryDirectory() as scratch:
        frames = None
        for k in range(runs):
            out = os.path.join(scratch, f"run{k}")
            simrun_s.append(run_simrun(out, flags))
            if frames is None:
                frames = poses(os.path.join(out, "metrics.csv"), model.nq)
            official_s.append(run_official(model, frames))
    s, o = statistics.median(simrun_s), statistics.median(official_s)
    print(f"simrun --traj circle {' '.join(flags)} (whole run): {s:.2f} s")
    print(f"mujoco.Renderer {mujoco.__version__}, the same {len(frames)} frames drawn alone: {o:.2f} s")
    print(f"official / simrun: {o / s:.2f} (medians of {runs}, alternating)")


if __name__ == "__main__":
    main()
