"""This project's robot descriptions, installed as the ``timescale.robots`` data package."""
