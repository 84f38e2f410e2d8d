"""Command line and (later) web app on top of the pipeline."""
