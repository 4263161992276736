# python -m vsr_mj.export morph=tripod [out=PATH]: write a robot and its arena as MJCF.
defaults:
  - export_schema        # the typed schema (vsr_mj/config/schemas.py): typos are errors
  - morph: worm          # which body: worm, biped, tripod or your own conf/morph/*.yaml
  - physics: voxelyze    # material and contact parameters
  - sim: paper           # timestep and integrator written into <option>
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

out: null                # XML path; default outputs/export/<morph.name>.xml (with run: <morph.name>-seed<seed>.xml)
run: null                # a run folder: export its best body (best.json; an evolved body too) in that run's physics and sim

hydra:
  output_subdir: null    # export writes only the XML
  run:
    dir: .
