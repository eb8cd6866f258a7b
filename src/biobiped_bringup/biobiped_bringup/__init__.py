"""Running the stack: processes, bags, experiments, reports, the biobiped CLI."""
