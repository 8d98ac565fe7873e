"""The figures: a run's radial density and diagnostics plots, and a study's figures
(matplotlib)."""
