"""`python -m vsr_mj.export morph=tripod [out=PATH]`: write a robot and its arena as MJCF XML.

`python -m vsr_mj.export run=DIR [out=PATH]` writes a run's best body instead (an evolved one
too: `morph=direct`, `morph=cppn`), in the physics and sim of that run.

Any Hydra override of the `morph`, `physics` and `sim` groups applies. The file loads with
`mujoco.MjModel.from_xml_path` and opens in MuJoCo's viewer (`python -m mujoco.viewer
--mjcf=PATH`); its keyframe `rest` holds every voxel at the rest side s0, and its bonds are the
tendon form (for the default `bond_layout=kernel`, whose beam MuJoCo alone cannot compute, the
`beam` tendons: the same beam, bending 95 %), springs at their rest lengths (the controls: vsr_mj sets each tendon's `springlength`
every control step; the file has no actuators). What the file cannot
hold is `vsr_mj.physics.simulation`'s part of the physics: at the default `physics.floor=centre` the
floor is vsr_mj's force law, so in a bare MuJoCo the robot falls through it (export with
`physics.floor=mujoco` for a file that stands on MuJoCo's own floor contact), and the
`strain_rate` damper's rest-rate term lives in the controls.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig

from vsr_mj import config
from vsr_mj.body import morphology_of
from vsr_mj.runs.cli import user_errors

config.register()


def export(cfg: DictConfig) -> Path:
    """Build the robot of a composed export config and write its MJCF; return the path.

    With `run=DIR`, the robot is that run's best body (an evolved body too, `vsr_mj.search.codesign`)
    in the physics and sim it was evolved in, read from DIR/best.json.
    """
    from vsr_mj.body.robot import Robot

    physics, sim = config.check_export(cfg)
    morph_cfg, name = cfg.morph, cfg.morph.name
    if cfg.run is not None:
        from vsr_mj.views.replay import best_config

        _, run_cfg = best_config(Path(cfg.run))
        physics, sim = config.to_object(run_cfg.physics, config.PhysicsConfig), config.to_object(run_cfg.sim, config.SimConfig)
        morph_cfg, name = run_cfg.morph, f"{run_cfg.morph.name}-seed{run_cfg.seed}"
    out = Path(cfg.out) if cfg.out else Path("outputs") / "export" / f"{name}.xml"
    if out.suffix.lower() != ".xml" or out.is_dir():
        raise config.ConfigError(f"out: {str(out)!r} must be the path of an .xml file")
    morph = morphology_of(morph_cfg)
    robot = Robot(morph, physics, sim)
    return robot.export(out)


@hydra.main(version_base="1.3", config_path="pkg://vsr_mj.conf", config_name="export")
def main(cfg: DictConfig) -> None:
    with user_errors("vsr_mj.export"):
        path = export(cfg)
    print(path.resolve())


if __name__ == "__main__":
    main()
