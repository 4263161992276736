"""Names vulture takes for unused that an interface requires (vulture reads this file beside the package).

The check: `python -m vulture vsr_mj tests/vulture_allow.py --min-confidence 80` (tests/test_layers.py).
"""

# ruff: noqa: B018, F821
typingctx  # numba's @intrinsic passes the typing context first
addr  # an @intrinsic's typed argument, used by its codegen through `args`
task_function  # hydra's Launcher.setup(hydra_context=, task_function=, config=) keyword
exc  # __exit__(*exc)
