"""Composition of the stack: launcher, topic recorder, in-process closed loop, scenarios and analyses."""
