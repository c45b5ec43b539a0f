"""dcg's analysis: reading finished runs back and drawing them, beside the library's core and the run harness.

* :mod:`dcg.analysis.runs`: a sweep's runs read back (tables, curves, curriculum distances) and compared over seeds
  (Welch's t-test, Mann-Whitney U);
* :mod:`dcg.analysis.plotting`: layout pictures, curves with 95 % confidence intervals, goals over time;
* :mod:`dcg.analysis.hand_render`: headless pictures of Shadow Hand poses, targets and a run's curriculum;
* :mod:`dcg.analysis.statistics`: the confirmatory tests (Welch, a permutation test, TOST, Holm's correction);
* :mod:`dcg.analysis.confirmatory`: the pre-registered study's plan, kept runs and generated table.

The analysis reads what the harness writes and imports the core and the harness, never the other way round. It needs
matplotlib and scipy (``pip install 'dcg[analysis]'``; the hand pictures also the ``robotics`` extra). Nothing is
imported here: import the submodules.
"""
