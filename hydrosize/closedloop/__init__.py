"""The designed controller and prefilter on the nonlinear circuit (sections 6.3, 6.6)."""
