"""The fixed set of perturbations of a robot's world, each a few config overrides derived from
the config's own values v; the robustness card (`vsr_mj.views.robustness`) evaluates a best under
each, and `ea.robust=true` evolves under one drawn per evaluation (`vsr_mj.search.problems`).

| perturbation   | overrides                                                                  |
|----------------|----------------------------------------------------------------------------|
| dt/2           | sim.timestep_s = v / 2, sim.n_sim = 2 v (the same simulated time)          |
| friction+20%   | physics.static_friction and physics.dynamic_friction = 1.2 v               |
| friction-20%   | the same, 0.8 v                                                            |
| E+20%, E-20%   | physics.youngs_modulus_pa = 1.2 v, 0.8 v                                   |
| mass+10%, -10% | physics.density_kg_m3 = 1.1 v, 0.9 v                                       |
| command-late   | sim.command_delay = v + 1: each command acts one control step later        |
| sensor-noise   | sim.sensor_noise = `SENSOR_NOISE`: each reading times 1 + 0.05 z (sensing) |

`sensor-noise` applies to controllers that sense only (a non-sensing controller reads nothing).
"""

from __future__ import annotations

from omegaconf import OmegaConf

PERTURBATIONS: dict[str, tuple[str, ...]] = {  # name -> override templates: "key*factor", "key+term" or "key=value"
    "dt/2": ("sim.timestep_s*0.5", "sim.n_sim*2"),
    "friction+20%": ("physics.static_friction*1.2", "physics.dynamic_friction*1.2"),
    "friction-20%": ("physics.static_friction*0.8", "physics.dynamic_friction*0.8"),
    "E+20%": ("physics.youngs_modulus_pa*1.2",),
    "E-20%": ("physics.youngs_modulus_pa*0.8",),
    "mass+10%": ("physics.density_kg_m3*1.1",),
    "mass-10%": ("physics.density_kg_m3*0.9",),
    "command-late": ("sim.command_delay+1",),
    "sensor-noise": ("sim.sensor_noise=0.05",),
}
SENSING_ONLY = ("sensor-noise",)
SENSOR_NOISE = 0.05  # a 5 % error per reading: a cheap strain gauge's or accelerometer's


def names(uses_sensing: bool) -> list[str]:
    """The perturbations that apply to a controller that senses (all) or does not (all but `SENSING_ONLY`)."""
    return [n for n in PERTURBATIONS if uses_sensing or n not in SENSING_ONLY]


def overrides(cfg, uses_sensing: bool) -> dict[str, list[str]]:
    """Each applicable perturbation's Hydra overrides, computed from `cfg`'s own values."""
    out = {}
    for name in names(uses_sensing):
        lines = []
        for t in PERTURBATIONS[name]:
            if "*" in t or "+" in t:
                key, term = t.split("*") if "*" in t else t.split("+")
                v = OmegaConf.select(cfg, key)
                w = v * float(term) if "*" in t else v + float(term)
                lines.append(f"{key}={int(round(w)) if isinstance(v, int) else repr(float(w))}")
            else:
                lines.append(t)
        out[name] = lines
    return out


def perturbed(cfg, lines: list[str]):
    """`cfg` with the overrides `lines` merged in (a new config; `cfg` is not changed)."""
    return OmegaConf.merge(cfg, OmegaConf.from_dotlist(lines))
