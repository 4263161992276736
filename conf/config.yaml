# python -m vsr_mj.main [overrides]: one evolutionary run with the paper's parameters.
defaults:
  - main_schema           # the typed schema (vsr_mj/config/schemas.py): typos and wrong types are errors
  - morph: worm           # body: worm, biped, tripod, or your own conf/morph/*.yaml
  - physics: voxelyze     # material and contact parameters (Kriegman's Voxelyze set-up)
  - sim: paper            # timestep, n_sim, substeps, integrator, Batch threads
  - controller: sensing   # sensing (eq. 2-3) or nonsensing (eq. 1)
  - env: even             # ground and gravity: even, uneven (the paper's two), hilly, steppy, slope
  - scenarios: paper      # the gravity schedules eq. 4-7 that env names
  - ea: afpo              # the optimiser: afpo (Algorithm 1) or cmaes (CMA-ES, same budget)
  - _self_
  - experiment: null      # a preset: smoke, paper_even, paper_uneven, ...
  - override hydra/help: vsr_mj  # --help: what it does, commands, exit statuses (conf/hydra/help/)
  - override hydra/launcher: processes  # -m: one process per job (a killed job fails alone); joblib, submitit_slurm on request

# Top-level keys, with their defaults in one place (`MainConfig` in vsr_mj/config/schemas.py): seed (0,
# seeds the EA's only random generator), resume (false: continue from the checkpoint in
# hydra.run.dir), quiet (false: no progress bar), record_trajectories (true), render.plot (true:
# trajectory.png at the end), render.video (false: also video.mp4 and strip.png), render.width,
# render.height, render.fps (640, 480, 30).

hydra:
  run:
    dir: outputs/${morph.name}-${env.name}-${controller.name}${vsr_mj.ea_suffix:${ea.name}}/seed${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${morph.name}-${env.name}-${controller.name}${vsr_mj.ea_suffix:${ea.name}}/seed${seed}  # -cmaes for ea=cmaes
  job:
    chdir: false
  output_subdir: null     # vsr_mj writes .hydra/ itself, once it holds the run folder's lock
  job_logging:
    handlers:
      file:
        class: vsr_mj.runs.cli.RunLog  # a FileHandler that never writes through a link
        delay: true       # main.log opens at its first line: a refused run leaves none
  callbacks:
    vsr_mj_run:           # makes a run's folder, one clear line if it cannot (vsr_mj/runs/cli.py)
      _target_: vsr_mj.runs.cli.RunCallback
    vsr_mj_sweep:         # locks the sweep folder; a failing job fails alone (vsr_mj/runs/sweep.py)
      _target_: vsr_mj.runs.sweep.SweepCallback
