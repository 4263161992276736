"""vsr_mj.body.vxa and vsr_mj.voxelyze: robots to and from the paper's engine (Voxelyze).

Round trips keep the lattice and the controller bit for bit; hostile files are refused with one
line naming the file, and nothing is written; the commands' exit statuses; and, where the engine
is built (`VSR_MJ_VOXELYZE` or /tmp/voxelyze/voxelyzeMain, docs/voxelyze.md), the parity card on
the reference's evolved controllers (benchmarks/data/evolved_public.csv, in the repository).
"""

import csv
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, cli, run_cli

from vsr_mj.body import morphology, vxa
from vsr_mj.config import MAX_EXTENT, ConfigError, PhysicsConfig

USER_BODY = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1], [2, 1, 1], [2, 0, 1]]  # 3-D, not a side view
BODIES = {name: morphology.builtin(name).voxels for name in ("worm", "biped", "tripod")} | {
    "user": morphology.from_voxels(USER_BODY).voxels
}
ENGINE = os.environ.get("VSR_MJ_VOXELYZE") or "/tmp/voxelyze/voxelyzeMain"
EVOLVED = ROOT / "benchmarks" / "data" / "evolved_public.csv"


def _theta(n, seed=0):
    rng = np.random.default_rng(seed)
    theta = np.empty(2 * n)
    theta[0::2] = rng.uniform(0.009, 0.011, n)
    theta[1::2] = rng.uniform(-10.0, 10.0, n)  # phases are unbounded
    return theta


def _write(path, voxels, theta, **kw):
    kw.setdefault("result_file", "result.xml")
    return vxa.write(path, voxels, theta[1::2], theta[0::2], **kw)


def _bits(a):
    return np.asarray(a, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("name", BODIES)
def test_vxa_to_vsr_mj_to_vxa_keeps_lattice_and_controller_bit_for_bit(tmp_path, name):
    voxels = BODIES[name]
    first = vxa.read(
        _write(
            tmp_path / "a.vxa",
            voxels,
            _theta(len(voxels)),
            dt_s=1.3e-4,
            n_steps=777,
            frequency_hz=37.0,
            amplitude_m=7e-4,
            gravity_m_s2=9.81,
        )
    )
    again = vxa.read(
        _write(
            tmp_path / "b.vxa",
            first.voxels,
            first.theta(),
            dt_s=first.dt_s,
            n_steps=first.n_steps,
            frequency_hz=first.frequency_hz,
            amplitude_m=first.amplitude_m,
            gravity_m_s2=first.gravity_m_s2,
        )
    )
    np.testing.assert_array_equal(again.voxels, first.voxels)
    np.testing.assert_array_equal(first.voxels, voxels)  # vsr_mj's voxel order, whatever the engine's
    assert (_bits(again.theta()) == _bits(first.theta())).all()
    for key in ("dt_s", "n_steps", "frequency_hz", "amplitude_m", "gravity_m_s2", "lattice_dim_m", "material", "damping"):
        assert getattr(again, key) == getattr(first, key), key
    assert (first.dt_s, first.n_steps, first.gravity_m_s2) == (1.3e-4, 777, 9.81)


@pytest.mark.parametrize("name", BODIES)
def test_vsr_mj_to_vxa_to_vsr_mj_keeps_theta_where_representable(tmp_path, name):
    voxels = BODIES[name]
    n = len(voxels)
    rng = np.random.default_rng(1)
    # values the file can hold exactly: a phase c * 2 pi, a rest side (1 + 0.75 v) L0
    exact = np.empty(2 * n)
    exact[1::2] = rng.uniform(-2.0, 2.0, n) * vxa.TWO_PI
    exact[0::2] = (1.0 + vxa.GROWTH_AMPLITUDE * rng.uniform(-0.13, 0.13, n)) * 0.01
    got = vxa.read(_write(tmp_path / "x.vxa", voxels, exact)).theta()
    assert (_bits(got) == _bits(exact)).all()
    # any theta: within a double's spacing where no stored value gives it back exactly
    theta = _theta(n, 2)
    got = vxa.read(_write(tmp_path / "y.vxa", voxels, theta)).theta()
    assert (np.abs(got - theta) <= 2 * np.spacing(np.abs(theta))).all()
    # the paper's default amplitude and frequency, and vsr_mj's own physics, come back as they went
    body = vxa.read(tmp_path / "y.vxa")
    p = PhysicsConfig()
    assert (body.amplitude_m, body.frequency_hz, body.lattice_dim_m) == (0.001, 40.0, p.side_m)
    m = body.material
    assert (m.youngs_modulus_pa, m.density_kg_m3, m.poisson_ratio, m.static_friction, m.dynamic_friction) == (
        p.youngs_modulus_pa,
        p.density_kg_m3,
        p.poisson_ratio,
        p.static_friction,
        p.dynamic_friction,
    )
    assert body.damping == {"link_damping_ratio": 1.0, "floor_damping_ratio": 0.8, "global_damping_ratio": 0.01}


def test_the_file_holds_the_engine_mapping(tmp_path):
    """Phase in cycles, the rest-size gene, the amplitude compensation, DtFrac and the step count, as the engine reads them."""
    text = _write(tmp_path / "w.vxa", BODIES["worm"], np.array([0.009, np.pi, 0.01, 0.0, 0.011, 0.5 * np.pi, 0.01, 0.0])).read_text()
    assert "<PhaseOffset>\n      <Layer><![CDATA[0.5,0.0,0.25,0.0]]>" in text

    def first_layer(tag):
        return [float(v) for v in text.split(f"<{tag}>")[1].split("<![CDATA[")[1].split("]]>")[0].split(",")]

    gene = first_layer("InitialVoxelSize")[0]
    assert (1.0 + 0.75 * gene) * 0.01 == 0.009 and math.isclose(gene, -0.1 / 0.75)  # s0 = (1 + GrowthAmplitude v) L0
    assert first_layer("TempAmpDamp") == [1.0 / (1.0 + gene), 1.0, 1.0, 1.0]  # the shrunken voxel's amplitude restored
    assert "<StopConditionValue>9999</StopConditionValue>" in text  # the engine takes value + 1 steps
    assert "<TempAmplitude>10.0</TempAmplitude>" in text  # 1 mm = 10 x CTE 0.01 x 1 cm
    frac = float(text.split("<DtFrac>")[1].split("<")[0])
    assert math.isclose(frac, 0.196696, rel_tol=1e-5)


def test_sides_outside_the_engine_range_are_refused(tmp_path):
    theta = _theta(4)
    theta[2] = 0.002  # below MinTempFact x L0
    with pytest.raises(ConfigError, match=r"voxel \[1, 0, 0\].*range"):
        _write(tmp_path / "w.vxa", BODIES["worm"], theta)
    assert not (tmp_path / "w.vxa").exists()


# ------------------------------------------------------------------------------------ hostile files
def _good_text(tmp_path) -> str:
    return _write(tmp_path / "good.vxa", BODIES["biped"], _theta(6)).read_text()


def _second_material(text, mech):
    mat = f'<Material ID="2"><MatType>0</MatType><Name>Other</Name><Mechanical>{mech}</Mechanical></Material>\n  </Palette>'
    return text.replace("</Palette>", mat, 1).replace("<![CDATA[1001]]>", "<![CDATA[1002]]>", 1)


def _double_first_damp(text):
    """The first voxel's TempAmpDamp doubled: it would move twice as far as the others."""
    head, rest = text.split("<TempAmpDamp>\n      <Layer><![CDATA[", 1)
    first, tail = rest.split(",", 1)
    return f"{head}<TempAmpDamp>\n      <Layer><![CDATA[{float(first) * 2!r},{tail}"


LAUGHS = (
    '<?xml version="1.0"?>\n<!DOCTYPE VXA [<!ENTITY a "hahahahaha">'
    + "".join(f'<!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">' for i in range(9))
    + "]>\n<VXA>&j;</VXA>\n"
)
EXTERNAL = '<?xml version="1.0"?>\n<!DOCTYPE VXA [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n<VXA><VXC><Palette/>&x;</VXC></VXA>\n'
HOSTILE = {
    "billion laughs": (lambda t: LAUGHS, "DTD, an entity"),
    "external entity": (lambda t: EXTERNAL, "DTD, an entity"),
    "lattice beyond MAX_EXTENT": (lambda t: t.replace("<X_Voxels>4</X_Voxels>", f"<X_Voxels>{MAX_EXTENT + 1}</X_Voxels>"), "MAX_EXTENT"),
    "malformed layer": (lambda t: t.replace("<![CDATA[1111]]>", "<![CDATA[111]]>", 1), "Layer 1: 3 cells"),
    "layer count": (lambda t: t.replace("<Z_Voxels>2</Z_Voxels>", "<Z_Voxels>3</Z_Voxels>"), "2 layers, Z_Voxels says 3"),
    "not a number": (
        lambda t: t.replace("<PhaseOffset>\n      <Layer><![CDATA[", "<PhaseOffset>\n      <Layer><![CDATA[nan", 1),
        "not a number",
    ),
    "second material": (
        lambda t: _second_material(t, "<Elastic_Mod>1e7</Elastic_Mod><Density>1e6</Density><CTE>0.01</CTE>"),
        "material ID '2' Name 'Other'",
    ),
    "passive material": (
        lambda t: _second_material(t, "<Elastic_Mod>5e6</Elastic_Mod><Density>1e6</Density><CTE>0</CTE>"),
        "material ID '2' Name 'Other': CTE 0: a passive",
    ),
    "material not in the palette": (lambda t: t.replace("<![CDATA[1001]]>", "<![CDATA[1005]]>", 1), "material 5, but the palette has 1"),
    "fixed region": (lambda t: t.replace("<NumBCs>0</NumBCs>", "<NumBCs>1</NumBCs><FRegion/>"), "fixed or forced regions"),
    "amplitudes differ": (lambda t: _double_first_damp(t), "eq. 1 has one amplitude"),
    "not connected": (
        lambda t: t.replace("<![CDATA[1001]]>", "<![CDATA[0001]]>", 1).replace("<![CDATA[1111]]>", "<![CDATA[1011]]>", 1),
        "not face-connected",
    ),
    "not XML": (lambda t: t[: len(t) // 2], "not well-formed"),
}


@pytest.mark.parametrize("case", HOSTILE)
def test_hostile_files_are_refused_in_one_line_naming_the_file(tmp_path, case):
    make, message = HOSTILE[case]
    path = tmp_path / "hostile.vxa"
    text = make(_good_text(tmp_path))
    path.write_text(text)
    with pytest.raises(ConfigError) as e:
        vxa.read(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and message in msg, msg
    out = tmp_path / "out"
    res = cli("vsr_mj.voxelyze", "import", str(path), "--out", str(out))
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and str(path) in res.stderr, res.stderr
    assert not out.exists()  # nothing written


def test_a_file_over_the_size_limit_is_refused_before_parsing(tmp_path):
    path = tmp_path / "big.vxa"
    with open(path, "wb") as f:
        f.truncate(vxa.MAX_FILE_BYTES + 1)  # sparse: no 16 MiB written
    with pytest.raises(ConfigError, match="more than a record may hold") as e:
        vxa.read(path)
    assert str(path) in str(e.value)


def test_a_vxd_without_a_simulator_is_read(tmp_path):
    text = _good_text(tmp_path)
    vxc = text[text.index("<VXC") : text.index("</VXC>") + len("</VXC>")]
    grow = "<Environment><GrowthAmplitude>0.75</GrowthAmplitude></Environment>"
    path = tmp_path / "body.vxd"
    path.write_text(f'<?xml version="1.0"?>\n<VXD>{grow}{vxc}</VXD>\n')
    body = vxa.read(path)
    assert (_bits(body.theta()) == _bits(vxa.read(tmp_path / "good.vxa").theta())).all()
    assert body.amplitude_m is None and body.dt_s is None and body.n_steps is None
    (tmp_path / "bare.vxd").write_text(f"<VXD>{vxc.replace('<PhaseOffset>', '<Nothing>').replace('</PhaseOffset>', '</Nothing>')}</VXD>")
    with pytest.raises(ConfigError, match="no GrowthAmplitude"):  # rest-size genes with no scale
        vxa.read(tmp_path / "bare.vxd")


# ------------------------------------------------------------------------------------------ commands
def test_export_and_import_in_process(tmp_path):
    out = tmp_path / "worm.vxa"  # a tripod, in a file named after another shipped body
    res = cli("vsr_mj.voxelyze", "export", "morph=tripod", "--out", str(out))
    assert res.returncode == 0, res.stderr
    res = cli("vsr_mj.voxelyze", "import", str(out))
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert info["morph"]["voxels"] == BODIES["tripod"].tolist() and len(info["theta"]) == 16
    folder = tmp_path / "imported"
    assert cli("vsr_mj.voxelyze", "import", str(out), "--out", str(folder)).returncode == 0
    assert info["morph"]["name"] == "worm_vxa" and "morph.name=worm_vxa" in info["overrides"]  # not shadowed by the shipped worm
    assert (folder / "morph" / "worm_vxa.yaml").is_file() and json.loads((folder / "theta.json").read_text())["theta"] == info["theta"]
    again = tmp_path / "again.vxa"
    res = cli(
        "vsr_mj.voxelyze",
        "export",
        "--theta",
        str(folder / "theta.json"),
        f"hydra.searchpath=[file://{folder}]",
        "morph=worm_vxa",
        "--out",
        str(again),
    )
    assert res.returncode == 0, res.stderr
    assert (_bits(vxa.read(again).theta()) == _bits(vxa.read(out).theta())).all()
    assert again.read_text().split("<Structure")[0].replace("again.result", "worm.result") == out.read_text().split("<Structure")[0]


@pytest.mark.parametrize(
    "args, message",
    [
        (["controller=sensing"], "only the non-sensing controller"),
        (["morph=nope"], "morph/nope"),
        (["sim.substeps=2"], "sim.substeps"),
        (["env=hilly"], "env.terrain"),
        (["--out", "x.xml"], "must be the path of a .vxa"),
    ],
)
def test_bad_exports_exit_2_and_write_nothing(tmp_path, args, message):
    res = cli("vsr_mj.voxelyze", "export", *args, cwd=tmp_path)
    assert res.returncode == 2 and message in res.stderr and res.stderr.count("\n") == 1, res.stderr
    assert not any(tmp_path.iterdir())


def test_a_theta_of_the_wrong_length_is_refused(tmp_path):
    (tmp_path / "theta.json").write_text("[0.01, 0.0]")
    res = cli("vsr_mj.voxelyze", "export", "--theta", str(tmp_path / "theta.json"), "--out", str(tmp_path / "w.vxa"))
    assert res.returncode == 2 and "theta.json: theta" in res.stderr, res.stderr
    assert not (tmp_path / "w.vxa").exists()


@pytest.mark.slow
def test_commands_exit_status_in_a_process_of_their_own(tmp_path):
    out = tmp_path / "w.vxa"
    assert run_cli("vsr_mj.voxelyze", "export", "morph=worm", "--out", str(out)).returncode == 0
    res = run_cli("vsr_mj.voxelyze", "import", str(out))
    assert res.returncode == 0 and json.loads(res.stdout)["morph"]["voxels"] == BODIES["worm"].tolist()
    (tmp_path / "bad.vxa").write_text(EXTERNAL)
    res = run_cli("vsr_mj.voxelyze", "import", str(tmp_path / "bad.vxa"))
    assert res.returncode == 2 and "bad.vxa" in res.stderr
    res = run_cli("vsr_mj.voxelyze", "export", "morph=nope", cwd=tmp_path)
    assert res.returncode == 2 and not (tmp_path / "outputs").exists()
    res = run_cli("vsr_mj.voxelyze", "card", "--engine", str(tmp_path / "no-engine"), env={"VSR_MJ_VOXELYZE": ""})
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "no-engine" in res.stderr


@pytest.mark.slow
def test_a_runs_best_exports_with_its_theta(tmp_path, finished_run):
    out = tmp_path / "best.vxa"
    res = cli("vsr_mj.voxelyze", "export", "--run", str(finished_run), "--out", str(out))
    assert res.returncode == 0, res.stderr
    best = json.loads((finished_run / "best.json").read_text())
    got = vxa.read(out)
    assert got.voxels.tolist() == best["morph"]["voxels"]
    assert np.allclose(got.theta(), best["theta"], rtol=0, atol=1e-15)
    assert got.n_steps == best["config"]["sim"]["n_sim"]


@pytest.mark.slow
def test_a_codesigned_best_body_exports(tmp_path):
    run = tmp_path / "run"
    res = cli("vsr_mj.main", "experiment=smoke", "morph=direct", "controller=nonsensing", f"hydra.run.dir={run}")
    assert res.returncode == 0, res.stderr
    res = cli("vsr_mj.voxelyze", "export", "--run", str(run), "--out", str(tmp_path / "best.vxa"))
    assert res.returncode == 0, res.stderr
    best = json.loads((run / "best.json").read_text())
    assert vxa.read(tmp_path / "best.vxa").voxels.tolist() == best["morph"]["voxels"]


# ------------------------------------------------------------------------------------- the parity card
def _evolved(morph: str) -> list[float]:
    with open(EVOLVED, newline="") as f:
        row = next(r for r in csv.DictReader(f) if r["morph"] == morph and r["controller"] == "nonsensing" and r["seed"] == "0")
    return json.loads(row["theta"])


@pytest.mark.skipif(not Path(ENGINE).is_file(), reason=f"no Voxelyze engine at {ENGINE} (set VSR_MJ_VOXELYZE; docs/voxelyze.md builds one)")
@pytest.mark.parametrize("morph", ["worm", "biped", "tripod"])
def test_parity_card_agrees_with_the_engine(tmp_path, morph):
    from vsr_mj import voxelyze

    theta = tmp_path / "theta.json"
    theta.write_text(json.dumps(_evolved(morph)))
    rob = voxelyze.robot([f"morph={morph}", "env.gravity_norm=9.81"], theta_file=theta)  # the reference's gravity
    c = voxelyze.card(rob, voxelyze.engine_binary(ENGINE))
    assert c["same_sign"] and 0.67 <= c["ratio"] <= 1.5, voxelyze.card_text(c)


def test_the_readmes_mjcf_and_voxelyze_recipe_runs_as_printed(tmp_path):
    """Every line of the README's "MJCF and Voxelyze files" block, in a folder of its own (the card
    with this machine's engine where there is one, else its refusal without one)."""
    import shlex

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text[text.index("## MJCF and Voxelyze files") :].split("```bash\n", 1)[1].split("```", 1)[0]
    lines = [shlex.split(line.split("  #")[0]) for line in block.splitlines() if line.startswith("python -m ")]
    assert [a[2] for a in lines] == ["vsr_mj.export", "vsr_mj.voxelyze", "vsr_mj.voxelyze", "vsr_mj.main", "vsr_mj.voxelyze"]
    for args in lines:
        module, rest = args[2], args[3:]
        if rest[0] == "card":
            rest = [a if a != "PATH/voxelyzeMain" else ENGINE for a in rest]
        if module == "vsr_mj.main":
            rest = [*rest, f"hydra.run.dir={tmp_path / 'run'}"]
        res = cli(module, *rest, cwd=tmp_path)
        if rest[0] == "card" and not Path(ENGINE).is_file():
            assert res.returncode == 2 and ENGINE in res.stderr, res.stderr
            continue
        assert res.returncode == 0, (args, res.stderr)
    assert (tmp_path / "outputs/export/tripod.xml").is_file() and vxa.read(tmp_path / "outputs/export/biped.vxa").voxels.shape == (6, 3)
    assert (tmp_path / "outputs/import/theta.json").is_file() and (tmp_path / "run" / "result.json").is_file()


def test_a_body_from_a_vxa_path_in_the_config_runs_and_records_its_voxels(tmp_path):
    """`morph=vxa morph.vxa=PATH`: the file's body is the run's (recorded as voxels in best.json);
    a bad file or a second way to give the body is one line, and no run folder."""
    from vsr_mj.body import morphology_of
    from vsr_mj.config import MorphologyError, compose

    path = tmp_path / "tripod.vxa"
    assert cli("vsr_mj.voxelyze", "export", "morph=tripod", "--out", str(path)).returncode == 0
    run = tmp_path / "run"
    res = cli("vsr_mj.main", "morph=vxa", f"morph.vxa={path}", "experiment=smoke", f"hydra.run.dir={run}")
    assert res.returncode == 0, res.stderr
    best = json.loads((run / "best.json").read_text())
    assert best["morph"]["voxels"] == BODIES["tripod"].tolist()
    with pytest.raises(MorphologyError, match="exactly one of morph.layers, morph.voxels and morph.vxa"):
        morphology_of(compose(["morph=worm", f"+morph.vxa={path}"]).morph)
    bad = tmp_path / "bad.vxa"
    bad.write_text("<VXA><unclosed")
    res = cli("vsr_mj.main", "morph=vxa", f"morph.vxa={bad}", "experiment=smoke", f"hydra.run.dir={tmp_path / 'no'}")
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and str(bad) in res.stderr and not (tmp_path / "no").exists()
