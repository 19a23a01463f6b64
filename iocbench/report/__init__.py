"""The report face: claims computed from results, figures, and the self-contained HTML report."""
