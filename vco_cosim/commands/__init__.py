"""Sub-commands of the `vco-cosim` CLI, one module each (see `vco_cosim.cli`)."""
