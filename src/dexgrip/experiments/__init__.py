"""dexgrip.experiments: reproductions of the paper's figures.

- :mod:`dexgrip.experiments.fig5`: tabular agents on the z-rotation skill (``run_fig5``;
  ``dexgrip reproduce fig5``).
- :mod:`dexgrip.experiments.fig6`: tile coding, RBFs and LSPI against the tabular baseline
  (``run_fig6``; ``dexgrip reproduce fig6``).
- :mod:`dexgrip.experiments.seeded`: what Figs. 5 and 6 share: seed lists, the two variants
  (from scratch, warm-started), the pool of (agent, variant, seed) jobs, the curve CSV.
- :mod:`dexgrip.experiments.bands`: the t interval of a mean over seeds.
- :mod:`dexgrip.experiments.band_report`: the banded figure and the summary table.
- :mod:`dexgrip.experiments.warm_start`: the gait's rollouts and the warm start of the
  feature agents.
- :mod:`dexgrip.experiments.fig7`: high-level actions per learning episode.
- :mod:`dexgrip.experiments.timing`: the learning-time table.
"""
