"""MJCF export: the CLI, the file's contents, a bit-identical reload, and bad arguments."""

import copy

import mujoco
import numpy as np
import pytest
from conftest import built, cli

from vsr_mj.body.robot import voxel_name


def test_export_cli_writes_a_loadable_file(tmp_path):
    out = tmp_path / "sub" / "tripod.xml"
    res = cli("vsr_mj.export", "morph=tripod", f"out={out}")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == str(out.resolve())
    m = mujoco.MjModel.from_xml_path(str(out))
    r = built("tripod")
    assert (m.nbody, m.ntendon, m.nu) == (r.model.nbody, r.model.ntendon, r.model.nu)
    for v in r.morph.voxels:
        assert m.body(voxel_name(v)).id >= 1
    key = m.key("rest")
    rest = m.tendon_lengthspring[:, 0]  # the springs at rest: every voxel at s0
    np.testing.assert_allclose(rest, r.rest_lengths(), rtol=5e-6)  # XML keeps 6 digits
    np.testing.assert_allclose(rest, r.controls(np.full((1, r.n), r.s0))[0], rtol=5e-6)
    np.testing.assert_array_equal(m.tendon_stiffness, r.model.tendon_stiffness)
    np.testing.assert_array_equal(key.qpos, r.rest_qpos())
    assert list(tmp_path.glob("sub/.*tmp")) == []  # nothing half-written left behind


def test_exported_model_simulates_bit_for_bit(tmp_path):
    r = built("biped")
    path = r.export(tmp_path / "biped.xml")
    loaded = mujoco.MjModel.from_xml_path(str(path))
    mine = copy.copy(r.model)  # its springs are rewritten below: leave the shared robot's alone
    rng = np.random.default_rng(3)
    datas = [mujoco.MjData(mine), mujoco.MjData(loaded)]
    for m, d in zip((mine, loaded), datas):
        mujoco.mj_resetDataKeyframe(m, d, m.key("rest").id)
    for _ in range(2000):
        ctrl = r.controls(r.s0 + rng.uniform(-0.001, 0.001, (1, r.n)))[0]
        for m, d in zip((mine, loaded), datas):
            m.tendon_lengthspring[:] = ctrl[:, None]  # the controls: the springs' rest lengths
            mujoco.mj_step(m, d)
    np.testing.assert_array_equal(datas[0].qpos, datas[1].qpos)
    np.testing.assert_array_equal(datas[0].qvel, datas[1].qvel)


def test_export_of_a_bad_morphology_fails_cleanly(tmp_path):
    out = tmp_path / "bad.xml"
    res = cli("vsr_mj.export", "morph.layers=[['#.#']]", f"out={out}")
    assert res.returncode == 2
    assert "morph.layers: the voxels are not face-connected" in res.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_export_rejects_a_typo_and_a_bad_value(tmp_path):
    res = cli("vsr_mj.export", "physics.youngs_modulus=1", f"out={tmp_path / 'x.xml'}")
    assert res.returncode == 1  # a Hydra composition error
    assert "Could not override 'physics.youngs_modulus'" in res.stderr and "Key 'youngs_modulus' not in 'PhysicsConfig'" in res.stderr
    res = cli("vsr_mj.export", "sim.timestep_s=-0.001", f"out={tmp_path / 'x.xml'}")
    assert res.returncode == 2 and "sim.timestep_s: must be > 0" in res.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.robustness
@pytest.mark.parametrize(
    "override, message",
    [
        ("out=robot.txt", "out: 'robot.txt' must be the path of an .xml file"),
        ("physics.side_m=inf", "physics.side_m: must be a finite number, got inf"),
        ("sim.timestep_s=0", "sim.timestep_s: must be > 0, got 0.0"),
    ],
)
def test_bad_export_arguments_write_nothing(tmp_path, override, message):
    res = cli("vsr_mj.export", override, cwd=tmp_path)
    assert res.returncode == 2 and message in res.stderr
    assert list(tmp_path.rglob("*")) == []


def test_a_kernel_robot_exports_its_tendon_form(tmp_path):
    """The compiled beam has no MJCF form: the file is the same robot with the `beam` tendons."""
    kernel, tendons = built("biped", layout="kernel"), built("biped")
    assert kernel.model.ntendon == 0 and tendons.model.ntendon == 5 * 17
    path = kernel.export(tmp_path / "biped.xml")
    assert path.read_text() == tendons.to_xml()
    assert mujoco.MjModel.from_xml_path(str(path)).ntendon == 5 * 17
