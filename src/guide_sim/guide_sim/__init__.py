"""Simulated world: participants, offline collection, live session, virtual human, user test."""
