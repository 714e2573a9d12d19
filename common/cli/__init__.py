"""Command-line front ends: shared flags and the ``hubot`` tool."""
