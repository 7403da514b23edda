"""Layer 1, running FMUs: SSP reading and writing, FMU instances, the master, third-party hosts,
validation against reference results. Knows FMUs and SSDs, not hydraulics."""
