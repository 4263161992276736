# `python -m vsr_mj.main --help` (Hydra's hydra/help, selected in conf/config.yaml): what the app
# does, the common commands, the exit statuses (vsr_mj/runs/cli.py, EXIT_*) and where the reference is,
# then the config groups. `--hydra-help` stays Hydra's. In `template`, `$APP_CONFIG_GROUPS` is
# filled in by Hydra (string.Template: a literal dollar sign would be written `$$`).
app_name: python -m vsr_mj.main

header: |
  usage: ${hydra.help.app_name} [--config-dir DIR] [-m] [key=value ...]

  Evolves the controllers of voxel-based soft robots in MuJoCo: one evolutionary run (the paper's
  Algorithm 1 and parameters by default; ea=cmaes for CMA-ES; morph=direct or morph=cppn evolves
  the body too) or, with -m, a sweep of runs, one per combination. A run writes its records
  (config.yaml, history.csv, checkpoint.json, best.json, result.json, main.log) into its folder,
  outputs/<morph>-<env>-<controller>/seed<seed> (-cmaes after <controller> for ea=cmaes), or
  hydra.run.dir=DIR.

  Common commands:
    one run (minutes): python -m vsr_mj.main morph=biped env=uneven controller=sensing
    continue it:       python -m vsr_mj.main morph=biped env=uneven controller=sensing resume=true
    tiny (seconds):    python -m vsr_mj.main experiment=smoke
    a local sweep:     python -m vsr_mj.main -m morph=worm,biped seed=0,1,2 hydra/launcher=processes
    its config only:   python -m vsr_mj.main --cfg job morph=biped env=uneven
    its best's video:  python -m vsr_mj.render outputs/biped-uneven-sensing/seed0
    body and brain:    python -m vsr_mj.main morph=direct controller=nonsensing sim=fast
    a sweep's report:  python -m vsr_mj.report multirun/DATE_TIME

  Exit status: 0 done; 1 a sweep with a failed job (2 if each was a config mistake), Hydra's own
  errors (a typo'd key), a bug; 2 a config or input mistake (one line naming the key) or an
  operating-system error (full disk); 3 every evaluation diverged (records written, no result);
  130 Ctrl-C, 143 SIGTERM to a sweep.

  Reference: README.md (Quick start, Running experiments, Config reference, Sweeps) and docs/
  (records.md: run records and resume; design.md: the model; reproduction.md: the paper's runs).

footer: |
  Any value: key=value (ea.n_gen=50, sim.n_sim=2000, seed=3); --cfg job prints every value.
  Your own options: --config-dir DIR with DIR/<group>/NAME.yaml, then group=NAME.
  Hydra's own flags and groups (hydra/launcher, hydra/sweeper): --hydra-help.

template: |
  ${hydra.help.header}
  == Config groups: group=option ==
  $APP_CONFIG_GROUPS
  ${hydra.help.footer}
