"""What is measured from a run: energies and moments, the breathing mode, the affine star,
the result lines and a study's findings."""
