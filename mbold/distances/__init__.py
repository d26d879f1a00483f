"""Learned and fixed distances between an image and a goal image (A.1, C)."""
