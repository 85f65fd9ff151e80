"""Runs over time: the vehicle's traverse of a scene, its outputs, bulldozing."""
