"""Evaluation: perception protocols now; policy suites, runner, metrics and reports with the policy work."""
