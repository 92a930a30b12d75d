"""Example games served to feint."""
