"""Gymnasium environments on highway-env: the intersection and following scenarios."""
