"""Layer 3, studies: the paper's reproduction and its reports, metrics (62)-(64), run results,
robustness sweeps, the hosts comparison, the bench."""
