"""Artefacts that take a designed controller (and the whole rig) out of vco-cosim:
controller FMUs (:mod:`.fmu`), C sources, SSP archives (:mod:`.ssp`)."""
