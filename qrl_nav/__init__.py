"""Quantum, hybrid and classical DDPG navigation for a differential-drive robot."""

__version__ = '0.1.0'
