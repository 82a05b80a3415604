"""Perception: clustering scan points, classifying clusters into shapes, tracking objects."""
