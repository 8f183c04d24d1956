"""The learner: push models of thesis 3.3 (B0, N1, N2, searched networks) and the analytic baseline, trained on
explorer datasets and written as model artifacts."""
