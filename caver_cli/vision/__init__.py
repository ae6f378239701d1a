"""Perception: point clouds, segmentation, candidate points and the five-part visual features."""
