"""The peer side by side: mink's differential IK with its CollisionAvoidanceLimit on simrun's
obstacle scene (tests/models/ur5e_obstacle.xml: the built-in UR5e and a post standing on the
built-in circle), with the same terms as simrun's defaults: the circle of radius 0.1 m at
0.5 Hz around (0.5, 0, 0.5) m for 4 s from the home keyframe, the attachment site's position
only, 5 mm kept from the post, pairs counted from 5 cm beyond that, speed limits of pi rad/s,
a 2 ms tick, the DAQP solver mink's examples use.

mink integrates its configuration (no physics), so it is judged on its own q: the deepest
penetration MuJoCo's collision finds between the arm and the post at any tick, the tracking
error RMS after 1 s away from the post (the same rule as tests/world.rs: no pair within 1 cm
of the margin, nor in the 0.2 s before), and the microseconds per tick of mink's solve. It
runs mink's velocity-damper row as written, whose room is divided by dt, and once with the
gain scaled by dt (the units simrun's row uses), to show what that changes.

    python3 -m venv target/mink-venv && target/mink-venv/bin/pip install mink==1.3.0 daqp
    target/mink-venv/bin/python examples/mink_obstacle.py
    target/mink-venv/bin/python examples/mink_obstacle.py tests/models/ur5e_box.xml box

The second form runs another scene and obstacle geom; each row also gives the RMS after 1 s
over the ticks whose goal is more than 10 cm from the obstacle, a box (the rule of
`examples/detour_bench.rs`, whose figures docs/collisions.md gives beside these). A third argument,
a trajectory file with a circle path (`trajectories/circle.toml`), runs its circle from its
start pose on the wrist_3_link body's origin, as simrun runs that file:

    target/mink-venv/bin/python examples/mink_obstacle.py tests/models/ur5e_box.xml box trajectories/circle.toml
"""

import math
import os
import sys
import time
import tomllib

import mink
import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SCENE = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "tests", "models", "ur5e_obstacle.xml")
OBSTACLE = sys.argv[2] if len(sys.argv) > 2 else "obstacle"
DT, DURATION, MARGIN, DETECTION = 0.002, 4.0, 0.005, 0.05


CIRCLE = {"center": [0.5, 0.0, 0.5], "radius": 0.1, "frequency": 0.5}
START, FRAME = None, ("attachment_site", "site")
if len(sys.argv) > 3:
    with open(sys.argv[3], "rb") as f:
        spec = tomllib.load(f)
    if spec["path"]["kind"] != "circle":
        sys.exit(f"mink_obstacle.py: {sys.argv[3]} is not a circle path")
    CIRCLE = spec["path"]
    START, FRAME = spec.get("start"), ("wrist_3_link", "body")
    DURATION = spec.get("duration", DURATION)


def goal(t):
    a = 2 * math.pi * CIRCLE["frequency"] * t
    c, r = CIRCLE["center"], CIRCLE["radius"]
    return np.array([c[0] + r * math.cos(a), c[1] + r * math.sin(a), c[2]])


def run(gain):
    model = mujoco.MjModel.from_xml_path(SCENE)
    data = mujoco.MjData(model)
    obstacle = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, OBSTACLE)
    arm_bodies = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link"]
    arm_geoms = [g for g in range(model.ngeom) if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g]) in arm_bodies]
    configuration = mink.Configuration(model)
    configuration.update_from_keyframe("home")
    if START is not None:
        configuration.update(np.array(START, dtype=float))
    task = mink.FrameTask(FRAME[0], FRAME[1], position_cost=1.0, orientation_cost=0.0, lm_damping=0.15)
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j): math.pi for j in range(model.njnt)}),
        mink.CollisionAvoidanceLimit(
            model,
            geom_pairs=[(arm_geoms, [obstacle])],
            gain=gain,
            minimum_distance_from_collisions=MARGIN,
            collision_detection_distance=MARGIN + DETECTION,
        ),
    ]
    ticks = int(round(DURATION / DT))
    errors, clearances, deepest, solve_s = [], [], 0.0, []
    def frame_pos():
        if FRAME[1] == "site":
            return data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, FRAME[0])]
        return data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, FRAME[0])]

    fromto = np.zeros(6)
    for k in range(ticks + 1):
        t = k * DT
        target = mink.SE3.from_rotation_and_translation(mink.SO3.identity(), goal(t))
        task.set_target(target)
        data.qpos[:] = configuration.q
        mujoco.mj_forward(model, data)
        errors.append((t, float(np.linalg.norm(frame_pos() - goal(t)))))
        near = [mujoco.mj_geomDistance(model, data, g, obstacle, MARGIN + DETECTION, fromto) for g in arm_geoms]
        clearances.append(min(near))
        for c in data.contact[: data.ncon]:
            if obstacle in (c.geom1, c.geom2):
                deepest = max(deepest, -c.dist)
        if k == ticks:
            break
        started = time.perf_counter()
        velocity = mink.solve_ik(configuration, [task], DT, "daqp", damping=1e-3, limits=limits)
        solve_s.append(time.perf_counter() - started)
        configuration.integrate_inplace(velocity, DT)
    clear = [c > MARGIN + 0.01 for c in clearances]
    window = int(round(0.2 / DT))
    away = [e for i, (t, e) in enumerate(errors) if t >= 1.0 and all(clear[max(0, i - window): i + 1])]
    rms = math.sqrt(sum(e * e for e in away) / len(away)) if away else float("nan")
    centre, half = model.geom_pos[obstacle], model.geom_size[obstacle]
    far = [e for (t, e) in errors if t >= 1.0 and np.linalg.norm(np.maximum(np.abs(goal(t) - centre) - half, 0)) > 0.1]
    rms_far = math.sqrt(sum(e * e for e in far) / len(far)) if far else float("nan")
    solve_s.sort()
    return deepest, rms, len(away), min(clearances), 1e6 * solve_s[len(solve_s) // 2], rms_far


print("| mink | deepest penetration | RMS away from it | ticks away | nearest distance | µs per solve (median) | RMS > 10 cm from it |")
print("|---|---|---|---|---|---|---|")
for name, gain in [("gain 0.85, room / dt (as written)", 0.85), ("gain 0.85 · dt (room per tick)", 0.85 * DT)]:
    deepest, rms, n, nearest, us, rms_far = run(gain)
    print(f"| {name} | {deepest * 1e3:.2f} mm | {rms * 1e3:.3f} mm | {n} | {nearest * 1e3:.2f} mm | {us:.0f} | {rms_far * 1e3:.1f} mm |")
