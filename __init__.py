"""gfobench: a benchmark suite for grasp-force optimization.

The subpackages are ``gfobench.problems`` (the grasp model, checker, file format and
instances), ``gfobench.solvers`` (one module per solver family behind one interface),
``gfobench.benchmarks`` (command line, suites, runner, metrics) and ``gfobench.report``
(HTML and CSV rendering).
"""

__version__ = "0.1.0"
