"""Robots and plants by name, URDF read/generate/validate, one adapter per engine (Pinocchio, Drake)."""
