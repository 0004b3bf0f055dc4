"""Spoken yes and no, offline: the listener and its judges, the word networks, the synthetic voices."""
