"""Sequences: plans of numbered steps, live limits with graded actions, the step runner."""
