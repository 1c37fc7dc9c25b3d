"""The command line, suites, load-ratio families, the runner, the results store, metrics."""
