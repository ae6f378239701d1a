"""The downstream tasks: calibration, evaluation, weight fitting, classification, imitation."""
