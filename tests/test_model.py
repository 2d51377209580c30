"""The UR3e MJCF against UR's published DH kinematics and data; the scenes load."""

import mujoco
import numpy as np
import pytest

from jerkadm_env.robots import kinematics
from jerkadm_env.robots.sim.plant import JOINT_NAMES, SCENES

N_CONFIGS = 50
FK_TOLERANCE = 1e-3  # m
ROT_TOLERANCE = 1e-6  # rotation-matrix entries


@pytest.fixture(scope="module")
def robot():
    model = mujoco.MjModel.from_xml_path(SCENES["robot"])
    return model, mujoco.MjData(model)


def test_flange_matches_dh_forward_kinematics(robot):
    model, data = robot
    rng = np.random.default_rng(12345)
    site = model.site("flange").id
    for _ in range(N_CONFIGS):
        q = rng.uniform(-np.pi, np.pi, size=6)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pose = kinematics.dh_forward(q)
        np.testing.assert_allclose(data.site_xpos[site], pose[:3, 3], atol=FK_TOLERANCE)
        np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), pose[:3, :3], atol=ROT_TOLERANCE)


def test_dh_zero_pose_by_hand():
    # At q = 0 the UR arm is stretched along -x: x = a2 + a3, y = -(d4 + d6), z = d1 - d5.
    p = kinematics.dh_forward(np.zeros(6))[:3, 3]
    k = kinematics
    np.testing.assert_allclose(
        p,
        [k.UR3E_DH_A[1] + k.UR3E_DH_A[2], -(k.UR3E_DH_D[3] + k.UR3E_DH_D[5]), k.UR3E_DH_D[0] - k.UR3E_DH_D[4]],
        atol=1e-12,
    )


def test_masses_limits_and_timestep(robot):
    model, _ = robot
    masses = [model.body_mass[model.body(f"link_{i}").id] for i in range(1, 7)]
    np.testing.assert_allclose(masses, kinematics.UR3E_LINK_MASSES)
    for i in range(1, 7):
        # CoM given in DH frame i = the body frame.
        np.testing.assert_allclose(model.body_ipos[model.body(f"link_{i}").id], kinematics.UR3E_LINK_COMS[i - 1])
    for name in JOINT_NAMES:
        j = model.joint(name)
        np.testing.assert_allclose(j.range, [-2 * np.pi, 2 * np.pi])
        assert model.dof_armature[j.dofadr[0]] > 0 and model.dof_frictionloss[j.dofadr[0]] > 0
    np.testing.assert_allclose(model.jnt_actfrcrange[:, 1], [54, 54, 28, 9, 9, 9])
    assert model.opt.timestep <= 0.0005
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


@pytest.mark.parametrize("scene", ["hand", "pole"])
def test_scenes_load(scene):
    model = mujoco.MjModel.from_xml_path(SCENES[scene])
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    assert model.site("ee").id >= 0 and model.site("flange").id >= 0
    assert model.nu == 18 and model.nq == 6


def test_hand_scene_spring_and_release():
    model = mujoco.MjModel.from_xml_path(SCENES["hand"])
    data = mujoco.MjData(model)
    tendon = model.tendon("hand_spring").id
    mocap = model.body_mocapid[model.body("hand").id]
    mujoco.mj_forward(model, data)
    data.mocap_pos[mocap] = data.site_xpos[model.site("ee").id] + [0.0, 0.0, 0.1]
    model.tendon_stiffness[tendon] = 500.0
    mujoco.mj_forward(model, data)
    assert np.abs(data.qfrc_passive).max() > 1.0  # the stretched spring pulls on the arm
    model.tendon_stiffness[tendon] = 0.0
    model.tendon_damping[tendon] = 0.0
    mujoco.mj_forward(model, data)
    passive_released = data.qfrc_passive.copy()
    model.tendon_stiffness[tendon] = 0.0
    data.mocap_pos[mocap] += 0.3
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qfrc_passive, passive_released, atol=1e-12)  # released: no hand force


def test_pole_collides_only_with_the_tool():
    model = mujoco.MjModel.from_xml_path(SCENES["pole"])
    pole = model.geom("pole_geom").id
    ee = model.geom("ee_geom").id
    assert model.npair == 1 and {model.pair_geom1[0], model.pair_geom2[0]} == {pole, ee}
    for g in range(model.ngeom):
        if g != ee:
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0, model.geom(g).name
