"""Every FMU slave class of the project, for tests that go over all FMUs (from the catalogue)."""

from __future__ import annotations

from ehss.components import catalogue

CONTROLLER_SLAVES = tuple(catalogue.load(c.slave) for c in catalogue.CONTROLLERS)
SLAVES = (catalogue.load(catalogue.PLANT.slave), *CONTROLLER_SLAVES)
