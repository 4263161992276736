"""`python -m vsr_mj.voxelyze`: robots to and from the paper's engine (Voxelyze), and the parity card.

    python -m vsr_mj.voxelyze export [--run DIR | --theta FILE.json] [--out FILE.vxa] [overrides ...]
    python -m vsr_mj.voxelyze import FILE.vxa [--out DIR]
    python -m vsr_mj.voxelyze card [--engine BIN] [--run DIR | --theta FILE.json] [overrides ...]

`export` writes a body and a non-sensing controller (eq. 1) as a `.vxa` that the engine
(`voxelyzeMain -f FILE.vxa`) and VoxCAD run: a built-in or user body (`morph=worm|biped|tripod`,
`morph.voxels`, `morph.layers`) with theta from `--theta` (a JSON list, or an object with
`theta`, as `import` writes it) or the default (every rest side s0, a travelling wave along x),
or a run's best body and controller (`--run DIR`, its best.json, a co-designed body too, read with
the trust checks of `vsr_mj.views.replay`). Overrides are Hydra's, of the main config
(`python -m vsr_mj.main --help`), `controller=nonsensing` and `sim=paper` by default.

`import` reads a `.vxa` or `.vxd` (as untrusted input: `vsr_mj.body.vxa`) and prints, as one
JSON object, the body (`morph.voxels`), the non-sensing theta and the overrides that give vsr_mj
the file's world; with `--out DIR` it writes DIR/theta.json (that object) and
DIR/morph/NAME.yaml (the body: `hydra.searchpath=[file://DIR] morph=NAME`).

`card` runs the same body and controller in both engines (vsr_mj as configured, `sim=paper` by
default; the engine on the exported file) and prints the two CoM displacements along x over the
same simulated time (mm), their ratio and whether they agree in sign. The engine is `--engine`
or $VSR_MJ_VOXELYZE; without one the card exits 2 with one line. The engine, built from the
paper's snapshot outside this repository, is a measuring instrument (docs/voxelyze.md says how).

The file's mapping of theta onto the engine's actuation (phase in cycles, amplitude through
TempAmplitude and CTE, rest sides through InitialVoxelSize and GrowthAmplitude, the compensated
amplitude scaling of shrunken voxels, the stop condition's off-by-one, dt through DtFrac) is
derived from the engine's source in `vsr_mj.body.vxa`'s docstring. What the file cannot hold is
refused (a sensing controller, several MuJoCo steps per control step, a terrain, gravity that
changes), or, for the physics settings the engine has no counterpart of, named on stderr.

Exit status: 0 done, 1 the engine failed, 2 bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vsr_mj import config
from vsr_mj.body import vxa
from vsr_mj.body.morphology import is_builtin
from vsr_mj.runs.cli import EXIT_FAILED, user_errors
from vsr_mj.system import records

PROG = "vsr_mj.voxelyze"
ENGINE_ENV = "VSR_MJ_VOXELYZE"  # the engine's binary when --engine is not given
NONSENSING = "vsr_mj.controllers.nonsensing.NonSensing"
# The engine's own physics: vsr_mj settings with another value have no counterpart in the file.
ENGINE_PHYSICS = {
    "bond_layout": "kernel",
    "bond_damper": "strain_rate",
    "command_acts": "next_step",
    "bond_frame": "switching",
    "global_damping_model": "kernel",
    "floor": "centre",
    "floor_depth": "commanded",
    "contact_stiffness_ratio": 2.0,
}


@dataclasses.dataclass(frozen=True)
class Robot:
    """A body and its eq. 1 controller as both engines get it.

    Attributes:
        name: a label (the morphology's, or the run's best).
        cfg: the composed main config it was built from (what vsr_mj evaluates).
        voxels: (n, 3) lattice cells in vsr_mj's voxel order.
        theta: (2 n,) eq. 1's theta.
        physics, sim: the typed physics and sim.
        amplitude_m, frequency_hz, gravity_m_s2: eq. 1's a and f, and g.
    """

    name: str
    cfg: object
    voxels: np.ndarray
    theta: np.ndarray
    physics: config.PhysicsConfig
    sim: config.SimConfig
    amplitude_m: float
    frequency_hz: float
    gravity_m_s2: float

    def write(self, path: Path, result_file: str | None = None) -> Path:
        """This robot as a `.vxa` (`vsr_mj.body.vxa.write`)."""
        return vxa.write(
            path,
            self.voxels,
            self.theta[1::2],
            self.theta[0::2],
            physics=self.physics,
            dt_s=self.sim.timestep_s,
            n_steps=self.sim.n_sim,
            frequency_hz=self.frequency_hz,
            amplitude_m=self.amplitude_m,
            gravity_m_s2=self.gravity_m_s2,
            result_file=result_file,
        )


def _compose(overrides: Sequence[str]):
    """The main config with `controller=nonsensing` and `sim=paper` unless overridden; one-line errors."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    given = {o.split("=", 1)[0].lstrip("+~") for o in overrides}
    base = [f"{k}={v}" for k, v in (("controller", "nonsensing"), ("sim", "paper")) if k not in given]
    try:
        return config.compose([*base, *overrides])
    except (HydraException, OmegaConfBaseException) as e:
        raise config.ConfigError(f"overrides: {str(e).splitlines()[0]}") from None


def robot(overrides: Sequence[str] = (), *, run: Path | None = None, theta_file: Path | None = None) -> Robot:
    """The robot of a command line: a run's best (`run`), or the composed body with `theta_file`'s theta or the default.

    Raises:
        ConfigError, RecordError: one line naming the key or the file.
    """
    from vsr_mj.controllers import InvalidParameters
    from vsr_mj.evaluation.build import build

    where = ""
    if run is not None:
        if overrides or theta_file is not None:
            raise config.ConfigError("--run: a run's best comes with its own world and theta; give no overrides or --theta with it")
        from vsr_mj.views.replay import best_config

        best, cfg = best_config(Path(run))
        where, name, given = f"{Path(run) / records.BEST}: ", f"{cfg.morph.name}-seed{cfg.seed}", best.theta
    else:
        cfg = _compose(overrides)
        name, given = str(cfg.morph.name), None
        if theta_file is not None:
            where, given = f"{theta_file}: ", _theta_of(Path(theta_file))
    if cfg.controller.cls != NONSENSING:
        raise config.ConfigError(
            f"{where}controller: {cfg.controller.name!r} ({cfg.controller.cls}); only the non-sensing controller of eq. 1 has a counterpart in the engine"
        )
    try:
        parts = build(cfg, capacity=None, nthread=1, allowed_controllers=() if run is not None else None)
    except config.ConfigError as e:
        raise config.ConfigError(f"{where}{e}") from None
    r, ctrl = parts.robot, parts.controller
    if given is None:  # every rest side s0, a wave travelling along x
        theta = np.empty(ctrl.n_params)
        theta[0::2] = ctrl.s0
        theta[1::2] = -2.0 * np.pi * r.morph.voxels[:, 0] / r.morph.extent[0]
    else:
        try:
            theta = ctrl.check(np.array([given], dtype=np.float64))[0]
        except (InvalidParameters, TypeError, ValueError) as e:
            raise records.RecordError(f"{where}theta: {str(e).splitlines()[0]}") from None
    lo, hi = ctrl.bounds()
    out = np.flatnonzero((theta < lo) | (theta > hi))
    if len(out):
        raise config.ConfigError(
            f"{where}theta[{out[0]}] = {theta[out[0]]!r}: outside [{lo[out[0]]!r}, {hi[out[0]]!r}], where vsr_mj clips the side and the engine would not; "
            "raise controller.delta_s_m"
        )
    sim = r.sim
    if sim.substeps != 1:
        raise config.ConfigError(f"{where}sim.substeps = {sim.substeps}: the engine sets the sides every step; use 1")
    evo = parts.evolution
    if parts.terrain.get(evo) is not None:
        raise config.ConfigError(f"{where}env.terrain: the engine's floor is flat")
    g = float(cfg.env.gravity_norm)
    if not np.array_equal(parts.gravity[evo], np.tile([0.0, 0.0, -g], (sim.n_sim, 1))):
        raise config.ConfigError(f"{where}scenario {evo!r}: its gravity changes or tilts; the engine's is a constant -{g:g} m/s^2 along z")
    from vsr_mj.controllers.nonsensing import NonSensing

    assert isinstance(ctrl, NonSensing)  # its class, checked above
    amplitude = ctrl.amplitude
    return Robot(name, cfg, np.array(r.morph.voxels), theta, r.physics, sim, amplitude, ctrl.frequency_hz, g)


def _theta_of(path: Path) -> list:
    """theta from a JSON file: a list of numbers, or an object with `theta` (as `import` and best.json hold it)."""
    data = records.read_json(path)
    if isinstance(data, dict):
        data = data.get("theta")
    if not isinstance(data, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in data):
        raise records.RecordError(f"{path}: expected a list of numbers, or an object whose `theta` is one")
    return data


def physics_notes(physics: config.PhysicsConfig) -> list[str]:
    """The physics settings the engine has no counterpart of (one line each; empty for the engine's own)."""
    notes = [f"physics.{k} = {getattr(physics, k)!r}: the engine's is {v!r}" for k, v in ENGINE_PHYSICS.items() if getattr(physics, k) != v]
    if not math.isclose(physics.angular_damping_ratio, 10.0 * physics.global_damping_ratio, rel_tol=1e-12):
        notes.append(f"physics.angular_damping_ratio = {physics.angular_damping_ratio!r}: the engine's is 10 x global_damping_ratio")
    return notes


def _note(physics: config.PhysicsConfig) -> None:
    for line in physics_notes(physics):
        print(f"{PROG}: note: {line}; the file cannot hold it", file=sys.stderr)


# --------------------------------------------------------------------------------------- import
def imported(path: Path) -> dict:
    """What `import` prints: the body, eq. 1's theta and the overrides that give vsr_mj the file's world."""
    body = vxa.read(path)
    defaults = config.PhysicsConfig()
    m = body.material
    physics = {
        "side_m": body.lattice_dim_m,
        "youngs_modulus_pa": m.youngs_modulus_pa,
        "density_kg_m3": m.density_kg_m3,
        "poisson_ratio": m.poisson_ratio,
        "static_friction": m.static_friction,
        "dynamic_friction": m.dynamic_friction,
        **body.damping,
    }
    over = [f"physics.{k}={v!r}" for k, v in physics.items() if getattr(defaults, k) != v]
    theta = body.theta()
    spread = float(np.max(np.abs(theta[0::2] - body.lattice_dim_m)))
    if spread > config.ControllerConfig.delta_s_m:
        over.append(f"controller.delta_s_m={math.nextafter(spread, math.inf)!r}")
    if body.amplitude_m is not None:
        over.append(f"controller.params.amplitude_m={body.amplitude_m!r}")
    if body.frequency_hz is not None:
        over.append(f"controller.frequency_hz={body.frequency_hz!r}")
    sim = {"timestep_s": body.dt_s, "n_sim": body.n_steps}
    over += [f"sim.{k}={v!r}" for k, v in sim.items() if v is not None and v != getattr(config.SimConfig(), k)]
    if body.gravity_m_s2 is not None and body.gravity_m_s2 != config.EnvConfig.gravity_norm:
        over.append(f"env.gravity_norm={body.gravity_m_s2!r}")
    voxels = body.voxels.tolist()
    name = config.check_name("morph.name", "".join(c if c.isalnum() or c in "-_" else "_" for c in path.stem) or "imported")
    if is_builtin(name):  # worm.vxa: morph=worm would be the shipped body, whatever the search path
        name += "_vxa"
    return {
        "morph": {"name": name, "voxels": voxels},
        "controller": "nonsensing",
        "theta": theta.tolist(),
        "material": {"id": m.id, "name": m.name},
        "overrides": [
            f"morph.name={name}",
            "morph.layers=null",
            f"morph.voxels={json.dumps(voxels, separators=(',', ':'))}",
            "controller=nonsensing",
            *over,
        ],
    }


def _write_import(info: dict, out: Path) -> list[Path]:
    name = info["morph"]["name"]
    morph = f"# Imported by vsr_mj.voxelyze from a Voxelyze file.\nname: {name}\nvoxels: {json.dumps(info['morph']['voxels'], separators=(',', ':'))}\n"
    return [records.write_json(out / "theta.json", info), records.write_text(out / "morph" / f"{name}.yaml", morph)]


# ----------------------------------------------------------------------------------------- card
def engine_binary(given: str | None) -> str:
    """The engine's binary: `given`, else $VSR_MJ_VOXELYZE; ConfigError if it is missing or not executable."""
    binary = given or os.environ.get(ENGINE_ENV)
    if not binary:
        raise config.ConfigError(f"no engine: give --engine PATH or set {ENGINE_ENV} to a voxelyzeMain (docs/voxelyze.md builds one)")
    found = shutil.which(binary) if os.sep not in binary else (binary if os.path.isfile(binary) and os.access(binary, os.X_OK) else None)
    if found is None:
        raise config.ConfigError(f"--engine: {binary!r} is not an executable file (docs/voxelyze.md builds voxelyzeMain)")
    return found


class EngineFailed(RuntimeError):
    """The engine ran but gave no result (it diverged, timed out or refused the file)."""


def run_engine(rob: Robot, binary: str, timeout_s: float = 300.0) -> vxa.EngineResult:
    """Simulate `rob` in the engine on its exported file; the result read back from the engine's trace."""
    with tempfile.TemporaryDirectory(prefix="vsr_mj-voxelyze-") as tmp:
        path, result = Path(tmp) / f"{rob.name}.vxa", Path(tmp) / "result.xml"
        rob.write(path, result_file=str(result))
        try:
            proc = subprocess.run([binary, "-f", str(path)], capture_output=True, text=True, timeout=timeout_s, cwd=tmp)
        except subprocess.TimeoutExpired:
            raise EngineFailed(f"{binary}: no result after {timeout_s:g} s (a diverged run never advances its time)") from None
        if not result.is_file():
            tail = " ".join((proc.stdout + proc.stderr).split())[-200:]
            raise EngineFailed(f"{binary}: wrote no result (exit status {proc.returncode}; {tail or 'no output'})")
        res = vxa.read_result(result, rob.physics.side_m)
    if res.n_steps != rob.sim.n_sim:
        raise EngineFailed(f"{binary}: ran {res.n_steps} steps, the file asks for {rob.sim.n_sim}")
    return res


def card(rob: Robot, binary: str, timeout_s: float = 300.0) -> dict:
    """The parity card of `rob`: both engines' +x CoM displacement over the same n_sim steps (mm), their ratio and sign."""
    from vsr_mj.evaluation.build import build

    engine_mm = run_engine(rob, binary, timeout_s).dx_m * 1e3
    parts = build(rob.cfg, capacity=1, nthread=1)
    assert parts.evaluator is not None  # capacity 1 builds one
    ev = parts.evaluator.evaluate(rob.theta[None])
    vsr_mm = float(ev.fitness_mm[0])
    return {
        "name": rob.name,
        "n_voxels": len(rob.voxels),
        "n_steps": rob.sim.n_sim,
        "dt_s": rob.sim.timestep_s,
        "vsr_mj_mm": vsr_mm,
        "voxelyze_mm": engine_mm,
        "ratio": vsr_mm / engine_mm if engine_mm else math.nan,
        "same_sign": bool(np.sign(vsr_mm) == np.sign(engine_mm)) and not ev.diverged[0],
        "diverged": bool(ev.diverged[0]),
    }


def card_text(c: dict) -> str:
    """The card as printed."""
    t = c["n_steps"] * c["dt_s"]
    return "\n".join(
        [
            f"parity card: {c['name']} ({c['n_voxels']} voxels), CoM displacement along +x over {c['n_steps']} steps of {c['dt_s'] * 1e3:g} ms ({t:g} s)",
            f"  vsr_mj:   {c['vsr_mj_mm']:10.3f} mm" + ("  (diverged)" if c["diverged"] else ""),
            f"  voxelyze: {c['voxelyze_mm']:10.3f} mm",
            f"  ratio vsr_mj / voxelyze: {c['ratio']:.3f}; same sign: {'yes' if c['same_sign'] else 'no'}",
        ]
    )


# ------------------------------------------------------------------------------------------ CLI
def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog=f"python -m {PROG}", description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = ap.add_subparsers(dest="command", required=True)
    for name, what in (
        ("export", "write a body and its non-sensing controller as a .vxa"),
        ("card", "the parity card: the same robot in vsr_mj and the engine"),
    ):
        p = sub.add_parser(name, help=what, description=what)
        src = p.add_mutually_exclusive_group()
        src.add_argument("--run", type=Path, help="a run folder: its best body and controller (best.json)")
        src.add_argument("--theta", type=Path, help="a JSON file: theta as a list, or an object with `theta`")
        p.add_argument("overrides", nargs="*", help="Hydra overrides of the main config (morph=..., physics.*, sim.*, controller.*)")
        if name == "export":
            p.add_argument("--out", type=Path, help="the .vxa to write (default outputs/voxelyze/NAME.vxa)")
        else:
            p.add_argument("--engine", help=f"the engine's voxelyzeMain (default ${ENGINE_ENV})")
            p.add_argument("--timeout", type=float, default=300.0, help="seconds the engine may take (default 300)")
    p = sub.add_parser("import", help="read a .vxa or .vxd: the body and its non-sensing theta", description="read a .vxa or .vxd")
    p.add_argument("file", type=Path)
    p.add_argument("--out", type=Path, help="a folder: write theta.json and morph/NAME.yaml there instead of printing")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    with user_errors(PROG):
        if args.command == "import":
            info = imported(args.file)
            if args.out is None:
                print(json.dumps(info))
            else:
                for path in _write_import(info, args.out):
                    print(path.resolve())
            return 0
        if args.command == "card":
            binary = engine_binary(args.engine)
        rob = robot(args.overrides, run=args.run, theta_file=args.theta)
        _note(rob.physics)
        if args.command == "export":
            out = args.out if args.out is not None else Path("outputs") / "voxelyze" / f"{rob.name}.vxa"
            if out.suffix.lower() != ".vxa" or out.is_dir():
                raise config.ConfigError(f"--out: {str(out)!r} must be the path of a .vxa file")
            print(rob.write(out).resolve())
            return 0
        try:
            result = card(rob, binary, args.timeout)
        except EngineFailed as e:
            print(f"{PROG}: error: {e}", file=sys.stderr)
            return EXIT_FAILED
        print(card_text(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
