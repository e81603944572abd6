"""Learned (model-free and hybrid) wrench and external-torque estimators."""
