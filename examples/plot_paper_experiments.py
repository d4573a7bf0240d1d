"""
Reproduce the paper's experiments
=================================

Validation (Fig. 3), generalisation to unseen aspect ratios (Fig. 4) and the
sensitivity to dx and dt (Figs. 5-6) of Yang & Hambleton, in one call.  The quick
mode runs on coarse grids in under half a minute; ``python plot_paper_experiments.py
--full`` uses the paper's sizes (dx = 0.01, dt = 0.005, 1e4 centres).
"""

# %%
import sys

from skgranular.experiments import reproduce, results_table

full = "--full" in sys.argv
# overwrite=True: a rerun replaces the results of the previous one (reproduce refuses
# a folder that holds them otherwise)
folder = "paper-results-full" if full else "paper-results"
results = reproduce(full=full, output_dir=folder, overwrite=True)
print(results_table(results))
