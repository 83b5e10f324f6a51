"""Experiments that produce the project's measured tables (run as ``python -m localizer.experiments.<name>``)."""
