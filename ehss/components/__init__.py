"""Layer 2, the project's FMUs: the catalogue of plant and controllers, build, SSP packages,
reference results, the parameter docs, the monolithic loop of the cores."""
