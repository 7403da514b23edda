"""Layer 0, files: atomic writing, cross-check CSV, output names, plots of recorded columns."""
