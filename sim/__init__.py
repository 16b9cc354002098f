"""The world and the harness: scenarios, the label-level generator (GEPE), the PyBullet
world, sound sources and binaural synthesis, the closed loop, evaluation and the CLI.

It composes :mod:`robot` (the body and its senses) and :mod:`dwmod` (the model).
"""
