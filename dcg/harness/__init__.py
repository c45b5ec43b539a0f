"""dcg's run harness: what the recipes (``recipes/``) build their runs with, beside the library's core.

* :mod:`dcg.harness.config`: YAML configs with a ``base:`` chain, ``key=value`` overrides, the kinds of entries and the
  :class:`~dcg.harness.config.Schema` that checks them (the recipes' own schemas are ``recipes/recipe_schemas.py``);
* :mod:`dcg.harness.goal_methods`: the registry of the goal methods the recipes run;
* :mod:`dcg.harness.tasks`: ``make_task(env)``, an env name turned into env factory, horizon, reward, targets and
  evaluation goals;
* :mod:`dcg.harness.run_folder`: a run's folder (config, metrics rows, checkpoints, resume);
* :mod:`dcg.harness.checkpoint`: files and folders written atomically, run files read as tensors only;
* :mod:`dcg.harness.stopping`: stopping a run on a plateau of its curves.

The harness imports the core (``dcg.envs``, ``dcg.proposers``, ...), never the other way round, and needs PyYAML
(``pip install 'dcg[harness]'``). Nothing is imported here: import the submodules.
"""
