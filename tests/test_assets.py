"""The shipped meshes and MJCF are exactly what the generator makes from the code."""

from __future__ import annotations

import subprocess
import sys

import mujoco
import trimesh

from safpick.sim import names
from safpick.sim.arm_model import ASSET_DIR, build_arm_spec

ROOT = ASSET_DIR.parent


def test_generated_assets_are_in_sync():
    result = subprocess.run(
        [sys.executable, str(ROOT / "assets" / "generate_assets.py"), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_meshes_are_closed_solids():
    for path in [
        *ASSET_DIR.joinpath("delta_arm", "meshes").glob("*.stl"),
        ASSET_DIR / "safflower" / "capitulum.stl",
    ]:
        mesh = trimesh.load(path)
        assert mesh.is_watertight, path
        assert mesh.volume > 0, path


def test_robot_structure():
    model = build_arm_spec().compile()
    # 3 shoulders + 6 ball-jointed rods + the free platform + the chassis slide.
    hinge, ball, free, slide = (
        mujoco.mjtJoint.mjJNT_HINGE,
        mujoco.mjtJoint.mjJNT_BALL,
        mujoco.mjtJoint.mjJNT_FREE,
        mujoco.mjtJoint.mjJNT_SLIDE,
    )
    kinds = list(model.jnt_type)
    assert kinds.count(hinge) == 3 and kinds.count(ball) == 6
    assert kinds.count(free) == 1 and kinds.count(slide) == 1
    assert model.neq == 6
    assert all(model.eq_type[i] == mujoco.mjtEq.mjEQ_CONNECT for i in range(model.neq))
    assert model.nu == 7
    for arm in names.ARMS:
        assert model.body_gravcomp[model.body(names.upper_arm_body(arm)).id] == 0  # the drives carry it
    assert model.site(names.TCP_SITE).id >= 0
    # Arm geoms never collide with each other.
    arm_geoms = [g for g in range(model.ngeom) if model.geom_conaffinity[g] or model.geom_contype[g]]
    for a in arm_geoms:
        for b in arm_geoms:
            assert not (model.geom_contype[a] & model.geom_conaffinity[b])
